# The mp3d validation suite, where the navigator's settings for the mp3d world are chosen
# before any run of navigator/configs/mp3d.yaml (`make eval SUITE=mp3d_val`): 60 mp3d val
# houses x 2 episodes, the baselines, Ours-CF and the Oracle with both semantics.
out: data/eval/mp3d_val
export: data/exports/mp3d
world: mp3d
split: val
first_house: 0
houses: 60
episodes_per_house: 2
methods: [RandomExp, FrontierExp, Ours-CF, Oracle]
figures: 0
predict_every: 8  # as navigator/configs/mp3d.yaml
