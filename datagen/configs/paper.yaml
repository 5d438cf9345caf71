# The paper-scale dataset: 6,000 small-world train houses x 8 episodes x 25 samples = 1.2 M samples
# (Zhu, Zhao, Kong 2022), for model/configs/paper.yaml. About 17 core-hours, extrapolated
# (reports/2026-12-13-benchmarks.md): run it on many cores or a cluster, e.g.
#   make data DATA=paper WORKERS=64
#   distnav data --config datagen/configs/paper.yaml --backend ray --address auto
out: data/datasets/paper
world: small
split: train
num_shards: 6000
episodes_per_shard: 8
steps_per_episode: 200
sample_every_steps: 8
frontier_fraction: 0.3
semantic_mode: gt
seed: 0
