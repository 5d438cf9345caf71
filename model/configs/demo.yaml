# The main job's short training (`make demo`): a few minutes on 2 CPU cores, on the small
# demo dataset, so that a newcomer sees every stage once. Not a model to judge the method by.
#   distnav train --config model/configs/demo.yaml      # writes data/demo/runs/ and data/demo/export/
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  precision: bf16-mixed
  max_epochs: 30
  max_time: "00:00:04:00"
  log_every_n_steps: 20
  limit_val_batches: 20
  enable_progress_bar: false
  default_root_dir: data/demo/runs
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: data/demo/runs, name: csv}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {monitor: val_loss, save_last: true, save_top_k: 1, filename: "best-{epoch}-{step}"}
model:
  width: 16
  regression: false
  lr: 1.0e-3
  channels_last: true
data:
  stores: [data/demo/dataset]
  batch_size: 8
  num_workers: 1
  val_fraction: 0.15
  augment: true
export_dir: data/demo/export
