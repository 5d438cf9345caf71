# The recipe of the shipped export (data/exports/shipped, its TRAINING.md), one config
# chain: each training stage's YAMLs are the stage before's plus its own, and `make
# reproduce` runs it (4.9 h on 2 cores, reports/2026-12-13-benchmarks.md; it never writes
# data/exports/shipped):
#   1. distnav data --config datagen/configs/default.yaml       -> data/datasets/default (30,000 samples)
#   2. distnav train --config model/configs/default.yaml        -> data/runs/default  (steps 0 -> 4,000)
#   3. ... default.yaml continue.yaml --ckpt_path <2's last.ckpt>
#                                                               -> data/runs/continue (steps 4,000 -> 8,000)
#   4. distnav data --config datagen/configs/extra.yaml         -> data/datasets/extra (60,000 samples)
#   5. ... default.yaml continue.yaml extra.yaml --ckpt_path <3's last.ckpt>
#                                                               -> data/runs/extra    (steps 8,000 -> 12,000)
#   6. ... default.yaml continue.yaml extra.yaml context.yaml --model.init_from <5's last.ckpt>
#                                                               -> data/runs/context, data/exports/context
# This file is stage 6, the wider view: the plain UNet sees 4.2 m around a cell
# (model/network.py), too little for the 2-8 m bins that choose among frontiers. This run
# adds three residual dilated blocks at the 1/8 level (dilations 2, 4, 8: a field of 309
# cells, the whole map for cells near its centre), initialises every other weight from
# stage 5's last checkpoint (the added blocks start as the identity, so step 0 is that
# model) and fine-tunes on both stores: 3,000 steps, a warm-up of 100 and a cosine from
# 3e-4 down to 5 %. A fresh run (step 0), not a resume: it overrides the network, the
# learning rate, the step budget, the run folder and the export.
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
