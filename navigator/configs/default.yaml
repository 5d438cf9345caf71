# The small world's suite (`make eval SUITE=default`; the default suite is mp3d.yaml): 20 small
# test houses x 3 episodes, every method with both semantics (12 rows of table II), the
# small world's export data/exports/shipped; 13.8 min on 2 cores
# (reports/2026-12-13-benchmarks.md). Every setting not named here is the evaluator's
# default (`distnav eval --help`).
#   distnav eval --config navigator/configs/default.yaml [--export data/exports/default]
export: data/exports/shipped
out: data/eval/default
world: small
split: test
first_house: 0
houses: 20
episodes_per_house: 3
