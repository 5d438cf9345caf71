# distnav eval --config navigator/configs/mp3d.yaml --semantics gt_map --workers 2 --figures 0 --methods Ours-PP --out data/eval/s24_test_pp_gt
export: data/exports/mp3d
out: data/eval/s24_test_pp_gt
world: mp3d
split: test
first_house: 0
houses: 100
scenes_dir: ''
episodes_per_house: 3
max_steps: 500
seed: 0
workers: 2
backend: local
methods:
- Ours-PP
semantics:
- gt_map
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
stall_window_steps: 50
stall_fallback_steps: 50
stall_fallback: frontier
figures: 0
figure_episodes: []
figure_methods:
- Ours-CF
strict: false
overwrite: false
