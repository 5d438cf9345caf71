# The paper's settings (Zhu, Zhao, Kong 2022): Adam, lr 1e-5, 1.2 M samples
# (`make data DATA=paper`, datagen/configs/paper.yaml). Writes data/runs/paper/ and data/exports/paper/.
#   make train CONFIG=model/configs/paper.yaml TRAIN_ARGS="--trainer.devices=8 --trainer.strategy=ddp"
#   (= distnav train --config model/configs/paper.yaml --trainer.devices=8 --trainer.strategy=ddp)
seed_everything: 0
trainer:
  accelerator: auto
  devices: auto
  strategy: auto
  precision: bf16-mixed
  max_epochs: 20
  log_every_n_steps: 100
  default_root_dir: data/runs/paper
  logger:
    - class_path: lightning.pytorch.loggers.TensorBoardLogger
      init_args: {save_dir: data/runs/paper, name: tb}
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: data/runs/paper, name: csv}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args: {monitor: val_loss, save_last: true, save_top_k: 1, filename: "best-{epoch}-{step}"}
model:
  width: 32
  lr: 1.0e-5
data:
  stores: [data/datasets/paper]
  batch_size: 32
  num_workers: 8
  val_fraction: 0.02
export_dir: data/exports/paper
