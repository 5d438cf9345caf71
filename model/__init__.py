"""The distance-prediction model: network, labels and loss, data module, training, export.

Lives here (issue 4): the ResBlock UNet as a plain `nn.Module`, bin labels and the
frontier-masked weighted cross-entropy / masked regression losses, the Lightning data
module over Zarr stores, the LightningModule and LightningCLI entry point, and the
safetensors export with its loader.

May import: torch, numpy, zarr, safetensors, `datagen` (categories, bins, the dataset
format). Only the training modules import Lightning; the network and the export loader
do not, so the navigator can load a model without it. Never imports `navigator`.
"""
