"""Reinforcement learning of SemExp's global policy (issue 23): the gymnasium environment
(env.py), the stable-baselines3 policy (policy.py) and its training job (train.py,
`distnav train-semexp`)."""
