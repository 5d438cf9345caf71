# Issue 20, the long-episode deficit on the model's side: given after model/configs/mp3d.yaml,
# it adds to each B_exp cell's cross-entropy the expected number of bins by which the
# prediction falls short of the truth (model/losses.py near_cost), weight 1. A far cell read
# near sends the navigator after a goal that is not there (the chased, switched goals of
# Ours-CF's long episodes, reports/2026-12-17-far-bins.md); a near cell read far only
# delays it. Everything else is mp3d.yaml's (data, network, partition, 6,000 steps, seed),
# so the two models compare on the loss alone.
#   distnav train --config model/configs/mp3d.yaml --config model/configs/mp3d_nearcost.yaml
#   # -> data/runs/mp3d_nearcost/, data/exports/mp3d_nearcost/
trainer:
  default_root_dir: data/runs/mp3d_nearcost
  logger:
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: data/runs/mp3d_nearcost, name: tb}
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: data/runs/mp3d_nearcost, name: csv}
model:
  near_cost_weight: 1.0
export_dir: data/exports/mp3d_nearcost
