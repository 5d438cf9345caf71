# The small world's training store (`make data DATA=default`, stage 1 of `make reproduce-small`):
# every setting but the world at DataGenConfig's default (datagen/dataset/generate.py; `distnav data --help` lists them):
# 600 train houses (0-599) x 2 episodes x 25 samples = 30,000 samples, seed 0; 13.6 min
# on 2 cores (reports/2026-12-13-benchmarks.md). The resolved settings land in
# data/datasets/default.config.yaml.
#   distnav data --config datagen/configs/default.yaml --workers 2
out: data/datasets/default
world: small
