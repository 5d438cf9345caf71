# The demo's store (`make demo`): 40 small-world train houses x 2 episodes x 25 samples = 2,000 samples.
#   distnav data --config datagen/configs/demo.yaml --workers 2
out: data/demo/dataset
world: small
num_shards: 40
episodes_per_shard: 2
