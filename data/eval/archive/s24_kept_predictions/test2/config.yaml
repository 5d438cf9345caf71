# distnav eval --config navigator/configs/mp3d.yaml --semantics detector --workers 2 --figures 0 --first-house 100 --houses 100 --methods Ours-CF RandomExp --out data/eval/s24_test2
export: data/exports/mp3d
out: data/eval/s24_test2
world: mp3d
split: test
first_house: 100
houses: 100
scenes_dir: ''
episodes_per_house: 3
max_steps: 500
min_start_margin_m: 1.0
seed: 0
workers: 2
backend: local
methods:
- Ours-CF
- RandomExp
semantics:
- detector
ablation: []
ssc_export: ''
semexp_export: ''
door_export: ''
bin_value: expected
value_smoothing_m: 0.5
predict_every: 8
goal_tie_m: 0.5
goal_done_radius_m: 0.75
fallback_hold_steps: 0
keep_predictions: false
stall_window_steps: 50
stall_fallback_steps: 50
stall_fallback: frontier
figures: 0
figure_episodes: []
figure_methods:
- Ours-CF
strict: false
overwrite: false
