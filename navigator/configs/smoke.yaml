# The smoke test's evaluation (`make smoke`): two episodes (2 small-world test houses x 1) of at most
# 100 steps, Ours-CF with the detector and the smoke export, no figures.
export: data/smoke/export
out: data/smoke/eval
world: small
houses: 2
episodes_per_house: 1
max_steps: 100
methods: [Ours-CF]
semantics: [detector]
figures: 0
