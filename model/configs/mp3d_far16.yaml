# Issue 20, the long-episode deficit on the model's side: model/configs/mp3d.yaml with one
# more bin, [1, 2, 4, 8, 16, inf] m, so that a cell read "far" (>= 8 m) says whether the goal
# is within 16 m or beyond: the strategies take an 8-16 m candidate over random exploration,
# and the class weights are 5, 4.2, 3.4, 2.6, 1.8, 1 (linear, DESIGN.md section 3). The same
# data, network, steps and seed as the 6,000-step mp3d export, so the two compare on the
# partition alone. Not adopted: on validation it falls back to random exploration almost
# never and chases noisy 8-16 m readings (success 0.70 against 0.85; reports/2026-12-17-far-bins.md).
#   distnav train --config model/configs/mp3d_far16.yaml   # -> data/runs/mp3d_far16/, data/exports/mp3d_far16/
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  precision: bf16-mixed
  max_epochs: 2
  max_steps: 6000
  max_time: "00:12:00:00"   # a guard over resumed runs too; the cosine schedule ends at max_steps
  log_every_n_steps: 50
  val_check_interval: 1000  # train batches between validations (and checkpoints)
  limit_val_batches: 100    # 800 validation samples from the held-out houses
  default_root_dir: data/runs/mp3d_far16
  logger:
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: data/runs/mp3d_far16, name: tb}
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: data/runs/mp3d_far16, name: csv}
  callbacks:
    - class_path: lightning.pytorch.callbacks.LearningRateMonitor
      init_args: {logging_interval: step}
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {monitor: val_loss, save_last: true, save_top_k: 1, filename: "best-{epoch}-{step}"}
model:
  width: 16
  context_dilations: [2, 4, 8]
  upsample: nearest
  regression: false
  partition_m: [1, 2, 4, 8, 16, .inf]   # one bin beyond the default's last edge
  lr: 1.0e-3
  lr_schedule: cosine
  warmup_steps: 200
  channels_last: true
data:
  stores: [data/datasets/mp3d]
  batch_size: 8
  num_workers: 2
  val_fraction: 0.1
  augment: true
export_dir: data/exports/mp3d_far16
