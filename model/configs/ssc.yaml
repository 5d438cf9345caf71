# SSCExp's scene completion (issue 22): the distance model's UNet (width 16, context blocks
# at 1/8, nearest upsampling) with one logit per target, trained on the mp3d distance store
# with the label "ground-truth distance == 0" (model/train/completion.py). 5,000 steps of
# batch 8 on a CPU; resumable like the distance model (--ckpt_path .../last.ckpt).
#   distnav train-ssc --config model/configs/ssc.yaml      # -> data/runs/ssc/, data/exports/ssc/
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  precision: bf16-mixed
  max_steps: 5000
  log_every_n_steps: 50
  val_check_interval: 1000
  limit_val_batches: 50
  default_root_dir: data/runs/ssc
  logger:
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: data/runs/ssc, name: tb}
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: data/runs/ssc, name: csv}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {monitor: val_loss, save_last: true, save_top_k: 1, filename: "best-{epoch}-{step}"}
model:
  width: 16
  context_dilations: [2, 4, 8]
  upsample: nearest
  lr: 1.0e-3
  pos_weight: 10.0
data:
  stores: [data/datasets/mp3d]
  batch_size: 8
  num_workers: 2
  val_fraction: 0.1
  augment: true
export_dir: data/exports/ssc
