# The loss on what the navigator asks. The navigator queries the model for a target only
# while none of it is on the map (once one is, it drives to it); about half of the training
# pairs (sample, target) have their target on the map already, and for them the distance is
# a distance transform of the input: easy, and most of the loss's near-bin weight (the
# figures, seen against unseen pairs: reports/2026-12-13-unseen-pair-loss.md).
# This run fine-tunes the context run's model (stage 6 of make reproduce, model/configs/context.yaml)
# with the loss on the unseen pairs only (seen_target_weight 0; val_loss_unseen and the
# val_unseen_* metrics are logged by every run, so runs compare on it): 2,400 steps, warm-up
# 100, cosine 2e-4 down to 5 %. An experiment, not part of the shipped export's chain (no
# make target). Writes data/runs/unseen/ and data/exports/unseen/. Given after the chain:
#   distnav train --config model/configs/default.yaml --config model/configs/continue.yaml \
#       --config model/configs/extra.yaml --config model/configs/context.yaml \
#       --config model/configs/unseen.yaml --model.init_from data/runs/context/tb/version_<newest>/checkpoints/last.ckpt
trainer:
  max_steps: 2400
  max_epochs: 2
  max_time: "00:01:30:00"
  default_root_dir: data/runs/unseen
  logger:
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: data/runs/unseen, name: tb}
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: data/runs/unseen, name: csv}
model:
  seen_target_weight: 0.0
  lr: 2.0e-4
  warmup_steps: 100
export_dir: data/exports/unseen
