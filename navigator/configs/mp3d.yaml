# The Matterport3D-scale suite (issue 20; `make eval SUITE=mp3d`): 100 mp3d test houses x 3
# episodes = 300 episodes, every method with both semantics (12 rows of table II), the
# export trained on the mp3d world (model/configs/mp3d.yaml -> data/exports/mp3d). Its
# episodes: median l 9.00 m, p90 17.29 m, 9.0 % of goals mapped after the look-around
# (`distnav stats --world mp3d --split test --houses 100 --episodes 300`,
# reports/2026-12-17-mp3d-data-and-speed.md).
# The network predicts every 4 steps: on 40 validation episodes (20 mp3d val houses x 2)
# Ours-CF's SPL was the same as with a prediction every step (-0.005 [-0.057, +0.048], paired),
# success -0.025 [-0.075, 0], at 2.2x less time per episode
# (reports/2026-12-17-mp3d-model-and-suite.md).
#   distnav eval --config navigator/configs/mp3d.yaml [--export data/exports/mp3d]
out: data/eval/mp3d
export: data/exports/mp3d
world: mp3d
split: test
first_house: 0
houses: 100
episodes_per_house: 3
figures: 2
predict_every: 4
