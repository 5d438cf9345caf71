# A second store for model/configs/extra.yaml (stage 4 of `make reproduce-small`): 60,000
# samples of the small world's train houses 600-1799 (after the default store's 0-599), seed 1; 24.2 min
# and 298 MB on 2 cores (reports/2026-12-13-benchmarks.md).
#   distnav data --config datagen/configs/extra.yaml --workers 2
out: data/datasets/extra
world: small
first_house: 600
num_shards: 1200
episodes_per_shard: 2
seed: 1
