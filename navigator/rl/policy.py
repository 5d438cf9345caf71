"""SemExp's network as a stable-baselines3 policy: the trunk of model/semexp_net.py is the
features extractor, shared by actor and critic (`net_arch=[]`: SB3's action and value heads
sit straight on its 256 features, as SemExp's `linear2` feeds its heads), PyTorch's default
initialisation (`ortho_init=False`), a state-independent log-std starting at 0.

    model = PPO("MultiInputPolicy", env, policy_kwargs=policy_kwargs(SemExpNetConfig()), ...)
    net = to_semexp_net(model.policy)     # the exportable model/semexp_net.SemExpNet

SB3 hands the extractor the Dict observation with the Discrete entries one-hot encoded and
the map as floats (a Box in [0, 1] is not an image to SB3, so it is not divided by 255).
"""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from model.semexp_net import SemExpNet, SemExpNetConfig, SemExpTrunk


class SemExpExtractor(BaseFeaturesExtractor):
    def __init__(self, observation_space: gym.spaces.Dict, network: dict):
        cfg = SemExpNetConfig(**network)
        super().__init__(observation_space, features_dim=cfg.hidden)
        shape = observation_space["map"].shape
        if shape != (cfg.in_channels, cfg.map_size_cells, cfg.map_size_cells):
            raise ValueError(f"the environment's maps are {shape}, the network's {SemExpNetConfig.__name__} "
                             f"{(cfg.in_channels, cfg.map_size_cells, cfg.map_size_cells)}")
        self.trunk = SemExpTrunk(cfg)

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        n = obs["map"].shape[0]  # SB3's one-hot Discrete entries come as (N, n) or, from its buffer, (N, 1, n)
        return self.trunk(obs["map"], obs["orientation"].reshape(n, -1).argmax(-1), obs["goal"].reshape(n, -1).argmax(-1))


def policy_kwargs(config: SemExpNetConfig) -> dict:
    from dataclasses import asdict

    return {"features_extractor_class": SemExpExtractor, "features_extractor_kwargs": {"network": asdict(config)},
            "net_arch": [], "ortho_init": False, "log_std_init": 0.0, "share_features_extractor": True}


def to_semexp_net(policy: ActorCriticPolicy) -> SemExpNet:
    """The policy's weights as a model/semexp_net.SemExpNet (a copy, on the CPU)."""
    ext = policy.features_extractor
    if not isinstance(ext, SemExpExtractor):
        raise TypeError(f"not a SemExp policy: its features extractor is {type(ext).__name__}")
    net = SemExpNet(ext.trunk.config)
    net.trunk.load_state_dict({k: v.detach().cpu() for k, v in ext.trunk.state_dict().items()})
    net.action_net.load_state_dict({k: v.detach().cpu() for k, v in policy.action_net.state_dict().items()})
    net.value_net.load_state_dict({k: v.detach().cpu() for k, v in policy.value_net.state_dict().items()})
    with torch.no_grad():
        net.log_std.copy_(policy.log_std.detach().cpu())
    return net.eval()
