"""The distance-prediction model: network, labels and loss, data pipeline, training, export.

Lives here: the ResBlock UNet as a plain `nn.Module` (`network`), bins from the stored
continuous distance and the frontier-masked weighted cross-entropy / masked regression
losses and metrics (`losses`), shard-aware reading of dataset stores (`dataset`), the
LightningDataModule (`datamodule`), the LightningModule (`module`), the LightningCLI entry
point (`train`), the safetensors export and its loader (`export`), the ablation runner
(`ablate`) and the training benchmark (`bench_train`).

May import: torch, numpy, zarr, safetensors, `datagen` (categories, bins, camera, the
dataset format) and `navigator.frontier` (the one definition of B_exp, shared by the loss
mask and the navigator). Only `datamodule`, `module`, `train` and `ablate` import
Lightning; `network` and `export` do not, so the navigator loads a model without it.
"""
