# distnav eval --config navigator/configs/mp3d_val.yaml --semantics detector --workers 2 --figures 0 --methods Ours-DEF --door-export data/exports/shipped_doors --predict-every 4 --out data/eval/s23_val_def_pe4
export: data/exports/mp3d
out: data/eval/s23_val_def_pe4
world: mp3d
split: val
first_house: 0
houses: 60
scenes_dir: ''
episodes_per_house: 2
max_steps: 500
seed: 0
workers: 2
backend: local
methods:
- Ours-DEF
semantics:
- detector
ablation: []
ssc_export: ''
semexp_export: ''
door_export: data/exports/shipped_doors
bin_value: expected
value_smoothing_m: 0.5
predict_every: 4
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
