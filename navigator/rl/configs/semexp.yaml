# SemExp's global policy (issue 23; `make train-semexp`): stable-baselines3 PPO with SemExp's
# settings (navigator/rl/train.py) on the mp3d world's training houses, detector frames,
# SemExp's reward (0.1 x geodesic drop + 0.02 x new explored m^2, no success reward),
# 3 M frames (SemExp: 10 M), 2 environments in worker processes, a checkpoint every
# 100 k frames and a validation (20 val houses x 2 episodes) every 250 k; the best val SPL
# is exported to data/exports/semexp. On 2 CPU cores: 83 frames/s, 3.3 h per million frames,
# so 3 M frames take about 10 h (`distnav bench semexp --world mp3d --frames 6000 --n-envs 2`,
# reports/2026-12-17-semexp-baseline.md); it checkpoints and resumes (--resume).
#   distnav train-semexp --config navigator/rl/configs/semexp.yaml [--resume]
world: mp3d
semantics: detector
success_reward: 0.0
out: data/runs/semexp
export_dir: data/exports/semexp
total_frames: 3000000
n_envs: 2
vec_env: subproc
n_steps: 50
batch_size: 50
n_epochs: 4
learning_rate: 2.5e-05
gamma: 0.99
gae_lambda: 1.0
clip_range: 0.2
clip_range_vf: 0.2
ent_coef: 0.001
vf_coef: 0.5
max_grad_norm: 0.5
seed: 0
checkpoint_every_frames: 100000
keep_checkpoints: 1  # the newest only: a checkpoint is 25 MB, and 30 of them would be 750 MB
val_every_frames: 250000
val_houses: 20
val_episodes_per_house: 2
torch_threads: 2  # the learner's updates, while the 2 environment processes wait
