# distnav eval --config navigator/configs/mp3d.yaml --methods Ours-PP Ours-DEF --semantics gt_map --door-export data/exports/shipped_doors --out data/eval/mp3d_pp_def_gt --workers 2 --figures 0
export: data/exports/mp3d
out: data/eval/mp3d_pp_def_gt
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
- Ours-DEF
semantics:
- gt_map
ablation: []
ssc_export: ''
semexp_export: ''
door_export: data/exports/shipped_doors
bin_value: expected
value_smoothing_m: 0.5
predict_every: 4
fallback_hold_steps: 0
stall_window_steps: 50
stall_fallback_steps: 50
figures: 0
figure_episodes: []
figure_methods:
- Ours-CF
strict: false
overwrite: false
