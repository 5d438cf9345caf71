# The validation suite, where settings were chosen before any test run
# (`make eval SUITE=val`; the mp3d world's is mp3d_val.yaml): 30 val houses x 3 episodes, RandomExp and Ours-CF with the detector, no figures.
out: data/eval/val
world: small
export: data/exports/shipped
split: val
houses: 30
methods: [RandomExp, Ours-CF]
semantics: [detector]
figures: 0
