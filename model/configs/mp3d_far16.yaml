# Issue 20, the long-episode deficit on the model's side: given after model/configs/mp3d.yaml,
# it adds one bin, [1, 2, 4, 8, 16, inf] m, so that a cell read "far" (>= 8 m) says whether
# the goal is within 16 m or beyond: the strategies take an 8-16 m candidate over random
# exploration, and the class weights are 5, 4.2, 3.4, 2.6, 1.8, 1 (linear, DESIGN.md
# section 3). Everything else is mp3d.yaml's (data, network, 6,000 steps, seed), so the two
# models compare on the partition alone. Not adopted: on validation it falls back to random
# exploration almost never and chases noisy 8-16 m readings (success 0.70 against 0.85;
# reports/2026-12-17-far-bins.md).
#   distnav train --config model/configs/mp3d.yaml --config model/configs/mp3d_far16.yaml
#   # -> data/runs/mp3d_far16/, data/exports/mp3d_far16/
trainer:
  default_root_dir: data/runs/mp3d_far16
  logger:
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: data/runs/mp3d_far16, name: tb}
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: data/runs/mp3d_far16, name: csv}
model:
  partition_m: [1, 2, 4, 8, 16, .inf]   # one bin beyond the default's last edge
export_dir: data/exports/mp3d_far16
