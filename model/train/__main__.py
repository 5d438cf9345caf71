"""`python -m model.train fit --config model/configs/default.yaml`: the LightningCLI (model.train.cli)."""

from model.train.cli import main

main()
