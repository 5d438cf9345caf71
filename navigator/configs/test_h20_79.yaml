# The small world's second, larger test draw (`make eval SUITE=test_h20_79`): test houses
# 20-79 x 3 episodes with the small world's export, the two baselines and Ours-CF with the detector, no figures.
out: data/eval/test_h20_79
world: small
export: data/exports/shipped
split: test
first_house: 20
houses: 60
methods: [RandomExp, FrontierExp, Ours-CF]
semantics: [detector]
figures: 0
