"""Training: data pipeline, LightningModule, LightningCLI, ablations, training benchmark.

The only code of distnav that imports Lightning. May import `model` (network, losses,
export) and `datagen` (spec, store, frontier). Never `navigator`.
"""
