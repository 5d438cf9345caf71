# A second cosine cycle for the default model: resume `make train`'s last checkpoint and
# train on to 8,000 steps (another ~4,100 steps, about an hour on 2 cores). It is given
# after the default config, so it only overrides the step budget, the run folder and the
# export. The learning rate restarts on the longer cosine (from the first resumed step on,
# the first one runs at the rate the run ended with): about 5.5e-4 at step 3,876 of
# 8,000, decaying to 5e-5 again at step 8,000.
#   make train-more    # = python -m model.train fit --config model/configs/default.yaml \
#                      #     --config model/configs/continue.yaml --ckpt_path <last.ckpt of make train>
trainer:
  max_steps: 8000
  max_epochs: 4
  max_time: "00:03:00:00"   # the guard counts the resumed run's time too
  default_root_dir: data/runs/long
  logger:
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: data/runs/long, name: tb}
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: data/runs/long, name: csv}
export_dir: data/exports/default
