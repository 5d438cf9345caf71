# The model of the Matterport3D-scale world (issue 20): trained from scratch on the mp3d
# store (datagen/configs/mp3d.yaml, 300,000 samples of 4,000 mp3d train houses), with the
# shipped export's network (width 16 and three context blocks at 1/8, dilations 2, 4, 8:
# a 309-cell field, model/network.py), since the larger houses ask for the wider view,
# with nearest upsampling (13 % faster on this CPU than bilinear;
# reports/2026-12-17-mp3d-data-and-speed.md).
# 6,000 steps of batch 8 (48,000 samples, 0.18 of an epoch of the 270,000 training samples;
# 10 % of the houses are held out for validation), a warm-up of 200 steps and a cosine from
# 1e-3 down to 5 %: what 2 CPU cores give in a working session (about 1.5 steps/s). The
# mp3d export's first 2,000 steps ran under a 30,000-step cosine (the plan before it was
# cut), the rest under this one (reports/2026-12-17-mp3d-model-and-suite.md). More steps
# are the first thing to try with more compute: the data support far more (4,000 more, to a
# val loss of 0.968, did not change validation SPL: reports/2026-12-17-long-episodes.md). It checkpoints every
# validation (every 1,000 steps), and a killed run resumes from its last.ckpt (a run that
# ends on the max_time guard exports what it has):
#   distnav train --config model/configs/mp3d.yaml                      # = make train CONFIG=model/configs/mp3d.yaml
#   distnav train --config model/configs/mp3d.yaml --ckpt_path data/runs/mp3d/tb/version_<n>/checkpoints/last.ckpt
# On a GPU: add --trainer.accelerator=gpu (and --data.num_workers=8). Writes data/runs/mp3d/
# and data/exports/mp3d/.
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
  default_root_dir: data/runs/mp3d
  logger:
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: data/runs/mp3d, name: tb}
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: data/runs/mp3d, name: csv}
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
export_dir: data/exports/mp3d
