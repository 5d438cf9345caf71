# The default training: this machine's CPU, the default dataset (`make data`), about an hour.
# python -m model.train fit --config model/configs/default.yaml
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  precision: bf16-mixed     # measured faster than fp32 on this CPU (make bench-train)
  max_epochs: 2
  max_time: "00:00:50:00"   # `make train` stays within an hour on 2 cores, validation included
  log_every_n_steps: 20
  val_check_interval: 250   # train batches between validations (the time limit may end an epoch)
  limit_val_batches: 60     # 480 validation samples from the held-out houses
  default_root_dir: data/runs/default
  logger:
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: data/runs/default, name: tb}
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: data/runs/default, name: csv}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {monitor: val_loss, save_last: true, save_top_k: 1, filename: "best-{epoch}-{step}"}
model:
  width: 16
  partition_m: [1.0, 2.0, 4.0, 8.0, .inf]
  regression: false
  lr: 1.0e-3                # 20 k samples: the paper's 1e-5 is for 1.2 M and barely moves here
  channels_last: true
data:
  stores: [data/datasets/default]
  batch_size: 8
  num_workers: 2
  val_fraction: 0.1
  augment: true
export_dir: data/exports/default
