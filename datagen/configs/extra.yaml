# A second store for model/configs/extra.yaml (stage 4 of `make reproduce`): 60,000
# samples of train houses 600-1799 (after the default store's 0-599), seed 1; about 25 min
# and 300 MB on 2 cores.
#   distnav data --config datagen/configs/extra.yaml --workers 2
out: data/datasets/extra
first_house: 600
num_shards: 1200
episodes_per_shard: 2
seed: 1
