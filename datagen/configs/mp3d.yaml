# The Matterport3D-scale training store (issue 20; the mp3d world, datagen/world/worlds.py):
# 4,000 mp3d train houses (0-3999) x 3 episodes x 25 samples = 300,000 samples, seed 0.
# 29.3 samples/s on 2 cores end to end (16.8 with one: `distnav bench data --world mp3d
# --episodes-per-shard 3`, reports/2026-12-17-mp3d-data-and-speed.md), so about 2.8 h;
# resumable (a rerun finishes the shards still missing).
#   distnav data --config datagen/configs/mp3d.yaml --workers 2      # = make data DATA=mp3d
out: data/datasets/mp3d
world: mp3d
num_shards: 4000
episodes_per_shard: 3
