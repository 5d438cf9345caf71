# More data for the default model: resume the continue run's last checkpoint (its final
# step, 8,000; the shipped export's run resumed from step 7,750, the last validation's, as
# that run then left it) and train on to 12,000 steps on the default store plus the store
# of datagen/configs/extra.yaml (60,000 samples of train houses 600-1799): 1,800 houses,
# 81,000 training samples. Stage 5 of `make reproduce` (see model/configs/context.yaml);
# given after default.yaml and continue.yaml, so it only overrides the step budget, the run
# folder, the export and the stores. The validation houses of the default store stay the
# same (each store's houses are split in turn, store 0 first) and the first 480 validation
# samples are theirs, so val_loss compares with the runs before; 120 houses of the extra
# store are held out as well.
# The resumed cosine is the one of a 12,000-step run: about 2.9e-4 after step 8,000 (3.2e-4
# after 7,750), down to 5e-5 at step 12,000 (70.5 min in the shipped chain:
# reports/2026-12-13-shipped-export.md).
# Writes data/runs/extra/ and data/exports/extra/.
#   distnav train --config model/configs/default.yaml --config model/configs/continue.yaml \
#       --config model/configs/extra.yaml --ckpt_path data/runs/continue/tb/version_<newest>/checkpoints/last.ckpt
trainer:
  max_steps: 12000
  max_epochs: 6
  max_time: "00:04:30:00"   # the guard counts the resumed runs' time too
  default_root_dir: data/runs/extra
  logger:
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: data/runs/extra, name: tb}
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: data/runs/extra, name: csv}
data:
  stores: [data/datasets/default, data/datasets/extra]
export_dir: data/exports/extra
