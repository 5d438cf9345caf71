"""SemExp training throughput (`distnav bench semexp`): frames per second of the environment
alone (random long-term goals, one process per environment) and of PPO training (the same
environments plus SB3's updates, SemExp's settings), on the world's training houses.

    distnav bench semexp [--world mp3d] [--frames 3000] [--n-envs 1 2]    # = python -m navigator.rl.bench_semexp

What `distnav train-semexp --total-frames N` will take is N / (the PPO figure).
"""

from __future__ import annotations

import dataclasses
import json
import tempfile
import time

import numpy as np

from datagen.stage_cli import save_results, stage_parser
from datagen.world.worlds import WORLDS
from navigator.rl.env import SemExpEnvConfig
from navigator.rl.train import SemExpTrainConfig, make_ppo, make_vec_env


def env_frames_per_s(cfg: SemExpTrainConfig, frames: int) -> float:
    """Frames per second of cfg.n_envs environments stepped with random goals."""
    venv = make_vec_env(cfg, cfg.seed)
    rng = np.random.default_rng(0)
    venv.reset()
    done_frames, t0 = 0, time.perf_counter()
    while done_frames < frames:
        venv.step_async(rng.uniform(-5, 5, (cfg.n_envs, 2)).astype(np.float32))
        _, _, _, infos = venv.step_wait()
        done_frames += sum(int(i.get("frames", 0)) for i in infos)
    rate = done_frames / (time.perf_counter() - t0)
    venv.close()
    return rate


def ppo_frames_per_s(cfg: SemExpTrainConfig, frames: int) -> float:
    """Frames per second of PPO training (rollouts and updates) with cfg's settings."""
    from stable_baselines3.common.callbacks import BaseCallback

    venv = make_vec_env(cfg, cfg.seed)
    model = make_ppo(cfg, venv, None)
    count = {"frames": 0}

    class Count(BaseCallback):
        def _on_step(self) -> bool:
            count["frames"] += sum(int(i.get("frames", 0)) for i in self.locals["infos"])
            return count["frames"] < frames

    t0 = time.perf_counter()
    model.learn(total_timesteps=10**9, callback=Count())
    rate = count["frames"] / (time.perf_counter() - t0)
    venv.close()
    return rate


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = stage_parser(__doc__, prog)
    ap.add_argument("--world", default="mp3d", choices=list(WORLDS), help="the world of the training houses")
    ap.add_argument("--frames", type=int, default=3000, help="frames per measurement (a PPO one needs a few updates: >= 2 x n_steps x 25 x n_envs)")
    ap.add_argument("--n-envs", type=int, nargs="+", default=[1, 2], help="environment counts, one measurement each")
    ap.add_argument("--out", default="data/bench/semexp", help="folder of results.json and config.yaml")
    a = ap.parse_args(argv)
    out = {}
    for n in a.n_envs:
        cfg = SemExpTrainConfig(env=SemExpEnvConfig(world=a.world), n_envs=n, out=tempfile.mkdtemp(), vec_env="subproc")
        env_rate = env_frames_per_s(cfg, a.frames)
        ppo_rate = ppo_frames_per_s(dataclasses.replace(cfg, n_steps=max(1, 100 // n), batch_size=50), a.frames)
        out[f"{n}_envs"] = {"env_frames_per_s": round(env_rate, 1), "ppo_frames_per_s": round(ppo_rate, 1),
                            "hours_per_million_frames": round(1e6 / ppo_rate / 3600, 2)}
        print(f"{n} environment(s): {env_rate:.0f} frames/s alone, {ppo_rate:.0f} with PPO "
              f"({1e6 / ppo_rate / 3600:.1f} h per million frames)", flush=True)
    print(json.dumps(out, indent=2))
    save_results(ap, a, a.out, out)


if __name__ == "__main__":
    main()
