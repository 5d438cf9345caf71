# The default training: this machine's CPU, the default dataset (`make data`); 56.8 min on
# 2 cores (reports/2026-12-13-benchmarks.md).
# Stage 2 of `make reproduce` (the shipped export's chain: see model/configs/context.yaml).
#   make train     # = distnav train --config model/configs/default.yaml
# Writes data/runs/default/ and data/exports/default/ (never the tracked data/exports/shipped).
# The distance partition is the model's default, DESIGN.md's [1, 2, 4, 8, inf] m (datagen/spec.py).
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  precision: bf16-mixed     # measured faster than fp32 on this CPU (make bench BENCH=train)
  max_epochs: 2
  max_steps: 4000           # 32,000 samples, 1.2 epochs of the 27,000 training samples
  max_time: "00:01:10:00"   # a guard; the cosine schedule ends at max_steps
  log_every_n_steps: 20
  val_check_interval: 500   # train batches between validations
  limit_val_batches: 60     # 480 validation samples from the held-out houses
  default_root_dir: data/runs/default
  logger:
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: data/runs/default, name: tb}
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: data/runs/default, name: csv}
  callbacks:
    - class_path: lightning.pytorch.callbacks.LearningRateMonitor
      init_args: {logging_interval: step}
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {monitor: val_loss, save_last: true, save_top_k: 1, filename: "best-{epoch}-{step}"}
model:
  width: 16
  regression: false
  lr: 1.0e-3                # peak; 30 k samples: the paper's 1e-5 is for 1.2 M and barely moves here
  lr_schedule: cosine       # warm-up, then a cosine down to 5% of the peak at max_steps
  warmup_steps: 100
  channels_last: true
data:
  stores: [data/datasets/default]
  batch_size: 8
  num_workers: 2
  val_fraction: 0.1
  augment: true
export_dir: data/exports/default
