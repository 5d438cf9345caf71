# The smoke test's store (`make smoke`): 2 small-world train houses x 1 episode of 24 steps, a sample
# every 8 steps: 6 samples, one house for training and one for validation.
#   distnav data --config datagen/configs/smoke.yaml
out: data/smoke/dataset
world: small
num_shards: 2
episodes_per_shard: 1
steps_per_episode: 24
sample_every_steps: 8
