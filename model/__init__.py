"""The middle layer: the distance-prediction network, its export, and its training.

- `model.network`: the ResBlock UNet as a plain `nn.Module`.
- `model.losses`: bins from the stored distance, the frontier-masked weighted
  cross-entropy and masked regression losses, table I's metrics.
- `model.export`: the safetensors export folder and its loader (no Lightning, no pickle).
- `model.train`: everything that trains: the shard-aware dataset (`dataset`), the
  LightningDataModule (`datamodule`), the LightningModule (`module`), the LightningCLI
  (`cli`, `python -m model.train fit`), checkpoint export (`export_ckpt`), the ablation
  runner (`ablate`) and the training benchmark (`bench_train`).

May import: torch, numpy, zarr, safetensors and `datagen` (spec, bins, the store format,
the frontier mask). Never `navigator`. Only `model.train` imports Lightning (both rules
are import-linter contracts in pyproject.toml), so the navigator loads a model without it.
"""
