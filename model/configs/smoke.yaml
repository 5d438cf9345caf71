# `make smoke`: the pipeline end to end in under 2 minutes, not a model: two training
# steps on the tiny store of datagen/configs/smoke.yaml, then (the Makefile) a resume from
# the last checkpoint for one more step, an export of that checkpoint and two episodes
# (navigator/configs/smoke.yaml). Writes data/smoke/runs/ and data/smoke/export/.
#   distnav train --config model/configs/smoke.yaml
#   distnav train --config model/configs/smoke.yaml --trainer.max_steps=3 --ckpt_path data/smoke/runs/checkpoints/last.ckpt
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  precision: bf16-mixed
  max_steps: 2
  max_epochs: 3
  limit_train_batches: 2
  limit_val_batches: 1
  num_sanity_val_steps: 0
  log_every_n_steps: 1
  enable_progress_bar: false
  enable_model_summary: false
  default_root_dir: data/smoke/runs
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: data/smoke/runs, name: csv}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {dirpath: data/smoke/runs/checkpoints, save_last: true, save_top_k: 0}
model:
  width: 8
  lr: 1.0e-3
data:
  stores: [data/smoke/dataset]
  batch_size: 1
  num_workers: 0
  val_fraction: 0.5
  augment: true
export_dir: data/smoke/export
