# A second cosine cycle for the default model: resume make train's last checkpoint and
# train on to 8,000 steps (74 min in the shipped chain: reports/2026-12-13-shipped-export.md).
# Stage 3 of `make reproduce` (the shipped export's chain: see model/configs/context.yaml);
# given after default.yaml, so it only overrides the step budget, the run folder and the
# export. make train's last.ckpt is its final step (4,000; the shipped export's run
# predates that and resumed from step 3,875, its last validation's). The first resumed step
# runs at the checkpoint's rate (5e-5); from the next one on the 8,000-step cosine applies:
# about 5.3e-4 at step 4,001, down to 5e-5 at step 8,000. Writes data/runs/continue/ and
# data/exports/continue/.
#   distnav train --config model/configs/default.yaml --config model/configs/continue.yaml \
#       --ckpt_path data/runs/default/tb/version_<newest>/checkpoints/last.ckpt
trainer:
  max_steps: 8000
  max_epochs: 4
  max_time: "00:03:00:00"   # the guard counts the resumed run's time too
  default_root_dir: data/runs/continue
  logger:
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: data/runs/continue, name: tb}
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: data/runs/continue, name: csv}
export_dir: data/exports/continue
