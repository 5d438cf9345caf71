# The validation suite, where settings are chosen before any test run (`make eval SUITE=val`):
# 30 val houses x 3 episodes, RandomExp and Ours-CF with the detector, no figures.
out: data/eval/val
split: val
houses: 30
methods: [RandomExp, Ours-CF]
semantics: [detector]
figures: 0
