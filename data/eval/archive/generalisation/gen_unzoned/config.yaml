# distnav eval --config navigator/configs/mp3d.yaml --houses 20 --episodes-per-house 2 --semantics detector --workers 2 --figures 0 --world mp3d_unzoned --methods Ours-CF RandomExp FrontierExp --out data/eval/gen_unzoned
export: data/exports/mp3d
out: data/eval/gen_unzoned
world: mp3d_unzoned
split: test
first_house: 0
houses: 20
scenes_dir: ''
episodes_per_house: 2
max_steps: 500
seed: 0
workers: 2
backend: local
methods:
- Ours-CF
- RandomExp
- FrontierExp
semantics:
- detector
ablation: []
ssc_export: ''
semexp_export: ''
door_export: ''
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
