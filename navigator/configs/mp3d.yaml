# The Matterport3D-scale suite (issue 20; `make eval SUITE=mp3d`): 100 mp3d test houses x 3
# episodes = 300 episodes, every method with both semantics (12 rows of table II), the
# export trained on the mp3d world (model/configs/mp3d.yaml -> data/exports/mp3d). Its
# episodes: median l 9.00 m, p90 17.29 m, 9.0 % of goals mapped after the look-around
# (`distnav stats --world mp3d --split test --houses 100 --episodes 300`,
# reports/2026-12-17-mp3d-data-and-speed.md).
# The network predicts every 8 steps: on the 120 mp3d validation episodes Ours-CF's SPL was
# the same as with a prediction every 4 (+0.001 [-0.025, +0.025], paired) at 27 % less time
# per episode (reports/2026-12-18-far-value.md), and every 4 had cost nothing against every
# step on 40 of them (reports/2026-12-17-mp3d-model-and-suite.md); Ours-DEF's validation at 8
# is not below 4 (+0.011 SPL). Every row of the archived table II is made at 8
# (data/eval/archive/s24_kept_predictions/table_ii, reports/2026-12-18-kept-predictions.md).
#   distnav eval --config navigator/configs/mp3d.yaml [--export data/exports/mp3d]
out: data/eval/mp3d
export: data/exports/mp3d
world: mp3d
split: test
first_house: 0
houses: 100
episodes_per_house: 3
figures: 2
predict_every: 8
