# A wider view for the default model: the plain UNet sees 4.2 m around a cell (model/network.py),
# too little for the 2-8 m bins that choose among frontiers. This run adds three residual
# dilated blocks at the 1/8 level (dilations 2, 4, 8: a field of 309 cells, the whole
# map for cells near its centre), initialises every other weight from make train-extra's last checkpoint
# (the added blocks start as the identity, so step 0 is that model) and fine-tunes on both
# stores: 3,000 steps, a warm-up of 100 and a cosine from 3e-4 down to 5 %. Exported to
# data/exports/context (copy it to data/exports/default to ship it).
# Given after default.yaml, continue.yaml and extra.yaml, it overrides the network, the
# learning rate, the step budget and the run folder; a fresh run (step 0), not a resume.
#   make train-context  # = python -m model.train.cli fit --config model/configs/default.yaml \
#                       #     --config model/configs/continue.yaml --config model/configs/extra.yaml \
#                       #     --config model/configs/context.yaml --model.init_from <last.ckpt of make train-extra>
trainer:
  max_steps: 3000
  max_epochs: 2
  max_time: "00:01:40:00"
  default_root_dir: data/runs/context
  logger:
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: data/runs/context, name: tb}
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: data/runs/context, name: csv}
model:
  context_dilations: [2, 4, 8]
  lr: 3.0e-4
  warmup_steps: 100
export_dir: data/exports/context
