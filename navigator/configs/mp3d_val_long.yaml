# The mp3d validation suite of long episodes (`make eval SUITE=mp3d_val_long`): val houses
# 60-159 (mp3d_val takes 0-59), one episode each, every start at least 15 m (geodesic)
# outside the success region, so l >= 15 m: 99 episodes (median l 16.6 m). Where the
# navigator's settings for the long episodes are tried before any test run
# (reports/2026-12-18-kept-predictions.md); the 120 episodes of mp3d_val hold only 26.
out: data/eval/mp3d_val_long
export: data/exports/mp3d
world: mp3d
split: val
first_house: 60
houses: 100
episodes_per_house: 1
min_start_margin_m: 15.0
methods: [RandomExp, Ours-CF, Oracle]
semantics: [detector]
figures: 0
predict_every: 8  # as navigator/configs/mp3d.yaml
