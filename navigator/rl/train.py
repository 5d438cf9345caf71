"""`distnav train-semexp`: SemExp's global policy trained with stable-baselines3 PPO on the
environment of navigator/rl/env.py (issue 23), selected on validation houses, exported in
the project's safe format (model/semexp_net.py).

    distnav train-semexp --config navigator/rl/configs/semexp.yaml          # = make train-semexp
    distnav train-semexp --config navigator/rl/configs/semexp.yaml --resume  # from out/checkpoints/

PPO's settings are SemExp's (reports/2026-12-17-semexp-reading.md section 4): Adam at
2.5e-5, gamma 0.99, no GAE (gae_lambda 1), clip 0.2 on the policy and the value, 4 epochs,
entropy 0.001, value 0.5, gradient norm 0.5. Where SB3 differs, it is SB3's: advantages
normalised per minibatch, the Gaussian sample clipped to the action box (the env applies
SemExp's sigmoid). The budget counts frames (low-level steps, as SemExp's 10 M
`num_training_frames`), not SB3's timesteps (one per long-term goal).

Writes, under `out`: tb/ (SB3's TensorBoard: rollout reward and success, train losses, and
rollout/spl, rollout/frames, val/success, val/spl), checkpoints/frames_<n>/ (policy weights
in safetensors, the optimiser state as tensors read back with torch.load(weights_only=True),
state.json: frames, timesteps, updates, the val history, the run's settings; the newest
`keep_checkpoints` of them, or all), val.jsonl (one line per
validation), config.yaml; and `export_dir`: the export of the best validation SPL (the last
policy's until a validation has run), config.json naming its frames and val scores.

Resuming restores the weights, the optimiser, the counters and the best score, and refuses
settings other than the run's (all but RESUMABLE_SETTINGS: the budget, the checkpoint and
validation intervals, the paths, how the environments are hosted); the
environments restart from a seed derived from the frames done (their simulators' states
are not saved), so a resumed run is not bit-identical to an uninterrupted one.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from datagen.stage_cli import checked, require, require_counts, save_config, stage_parser
from datagen.world.worlds import DEFAULT_WORLD, WORLDS
from model.semexp_net import SemExpNetConfig
from navigator.rl.env import SemExpEnvConfig


@dataclass(frozen=True)
class SemExpTrainConfig:
    env: SemExpEnvConfig = field(default_factory=SemExpEnvConfig)
    out: str = "data/runs/semexp"
    export_dir: str = "data/exports/semexp"
    total_frames: int = 3_000_000
    n_envs: int = 2  # worker processes (one per core)
    vec_env: str = "subproc"  # "subproc": one process per environment; "dummy": all in this process
    n_steps: int = 50  # long-term goals per environment per update (SemExp: 20 x 5 processes = 100 per update)
    batch_size: int = 50  # SemExp: 2 minibatches per update
    n_epochs: int = 4
    learning_rate: float = 2.5e-5
    gamma: float = 0.99
    gae_lambda: float = 1.0
    clip_range: float = 0.2
    clip_range_vf: float = 0.2
    ent_coef: float = 0.001
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    seed: int = 0
    checkpoint_every_frames: int = 100_000
    keep_checkpoints: int = 0  # the newest n checkpoints stay on disk; 0: all of them
    val_every_frames: int = 250_000
    val_houses: int = 20  # validation houses 0..n-1 of the world, val_episodes_per_house each (the evaluator's episodes)
    val_episodes_per_house: int = 2
    # torch threads of the learner process: its PPO updates run while the environments wait
    # (on-policy), so they may use every core; on an AVX2-only CPU an update is about half
    # of the wall time (reports/2026-12-18-cpu-precision.md)
    torch_threads: int = 1

    def __post_init__(self) -> None:
        require(self.vec_env in ("subproc", "dummy"), "vec_env", self.vec_env, f"vec_env must be 'subproc' or 'dummy', got {self.vec_env!r}")
        require_counts(self, "total_frames", "n_envs", "n_steps", "batch_size", "n_epochs", "checkpoint_every_frames",
                       "val_every_frames", "val_houses", "val_episodes_per_house", "torch_threads")
        require(isinstance(self.keep_checkpoints, int) and self.keep_checkpoints >= 0, "keep_checkpoints", self.keep_checkpoints,
                f"keep_checkpoints must be an integer >= 0 (0: keep all), got {self.keep_checkpoints!r}")
        require(self.batch_size <= self.n_steps * self.n_envs, "batch_size", self.batch_size, f"batch_size {self.batch_size} exceeds the rollout of n_steps x n_envs = {self.n_steps * self.n_envs}")
        for name in ("learning_rate", "gamma", "gae_lambda", "clip_range", "clip_range_vf", "ent_coef", "vf_coef", "max_grad_norm"):
            v = getattr(self, name)
            require(math.isfinite(v) and v >= 0, name, v, f"{name} must be finite and >= 0, got {v}")
        require(0 < self.learning_rate and 0 < self.gamma <= 1 and 0 < self.gae_lambda <= 1, "learning_rate", self.learning_rate,
                "need learning_rate > 0 and gamma, gae_lambda in (0, 1]")

    @property
    def network(self) -> SemExpNetConfig:
        return SemExpNetConfig(map_size_cells=self.env.navigator.mapper.local_size_cells)

    def run_settings(self) -> dict:
        """What defines the run, which a resume must not change: everything but the budget,
        the bookkeeping (RESUMABLE_SETTINGS) and the paths."""
        return json.loads(json.dumps({k: v for k, v in asdict(self).items() if k not in RESUMABLE_SETTINGS}))


# settings a resumed run may change: the budget, how often it checkpoints and validates,
# how many checkpoints it keeps, where it writes, and how its environments are hosted
RESUMABLE_SETTINGS = ("total_frames", "checkpoint_every_frames", "keep_checkpoints", "val_every_frames", "out", "export_dir",
                      "vec_env", "torch_threads")


def check_resume_settings(cfg: SemExpTrainConfig, state: dict, ckpt: Path) -> None:
    """Refuse a resume whose settings differ from the run's (saved in each checkpoint's
    state.json); a checkpoint from before this check holds none and takes cfg's."""
    saved = state.get("settings")
    if saved is None:
        return
    from navigator.eval.records import differences

    diff = differences(saved, cfg.run_settings(), limit=6)
    if diff:
        shown = ", ".join(diff)
        raise ValueError(f"--resume: checkpoint {ckpt} was trained with other settings ({shown}); only "
                         f"{', '.join(RESUMABLE_SETTINGS)} may change on a resume (or start a new run in another --out)")


def _make_env(cfg: SemExpEnvConfig, houses=None):
    """A picklable factory of one monitored environment (for SubprocVecEnv's workers)."""
    def make():
        import cv2
        import torch
        from stable_baselines3.common.monitor import Monitor

        from navigator.rl.env import SemExpEnv

        torch.set_num_threads(1)
        cv2.setNumThreads(1)
        return Monitor(SemExpEnv(cfg, houses), info_keywords=("is_success", "spl", "steps"))
    return make


def make_vec_env(cfg: SemExpTrainConfig, seed: int, houses=None):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    fns = [_make_env(cfg.env, houses) for _ in range(cfg.n_envs)]
    venv = SubprocVecEnv(fns, start_method="forkserver") if cfg.vec_env == "subproc" else DummyVecEnv(fns)
    venv.seed(seed)  # environment i: seed + i, at its first reset
    return venv


def make_ppo(cfg: SemExpTrainConfig, venv, tensorboard_log: str | None):
    from stable_baselines3 import PPO

    from navigator.rl.policy import policy_kwargs

    return PPO("MultiInputPolicy", venv, learning_rate=cfg.learning_rate, n_steps=cfg.n_steps, batch_size=cfg.batch_size,
               n_epochs=cfg.n_epochs, gamma=cfg.gamma, gae_lambda=cfg.gae_lambda, clip_range=cfg.clip_range,
               clip_range_vf=cfg.clip_range_vf, ent_coef=cfg.ent_coef, vf_coef=cfg.vf_coef, max_grad_norm=cfg.max_grad_norm,
               policy_kwargs=policy_kwargs(cfg.network), tensorboard_log=tensorboard_log, seed=cfg.seed, device="cpu", verbose=0)


# -- checkpoints ------------------------------------------------------------------------
def save_checkpoint(model, folder: Path, state: dict) -> Path:
    """Weights (safetensors), optimiser state (tensors; torch.load(weights_only=True)) and
    state.json, written to a temporary folder and renamed: whole or absent."""
    import torch
    from safetensors.torch import save_model

    tmp = folder.with_name(f".{folder.name}.tmp")
    tmp.mkdir(parents=True, exist_ok=True)
    save_model(model.policy, str(tmp / "policy.safetensors"))  # the shared extractor stored once
    torch.save(model.policy.optimizer.state_dict(), tmp / "optimizer.pt")
    (tmp / "state.json").write_text(json.dumps(state, indent=1))
    if folder.exists():
        import shutil

        shutil.rmtree(folder)
    os.replace(tmp, folder)
    return folder


def checkpoints(out: str | Path) -> list[Path]:
    """The run's checkpoint folders, oldest first."""
    return sorted((Path(out) / "checkpoints").glob("frames_*"), key=lambda p: int(p.name.split("_")[1]))


def latest_checkpoint(out: str | Path) -> Path | None:
    found = checkpoints(out)
    return found[-1] if found else None


def prune_checkpoints(out: str | Path, keep: int) -> list[Path]:
    """Remove all but the newest `keep` checkpoints (0: none removed); the removed ones."""
    import shutil

    old = checkpoints(out)[:-keep] if keep else []
    for folder in old:
        shutil.rmtree(folder)
    return old


def load_checkpoint(model, folder: Path) -> dict:
    import torch
    from safetensors import SafetensorError
    from safetensors.torch import load_model

    for name in ("policy.safetensors", "optimizer.pt", "state.json"):
        if not (folder / name).is_file():
            raise FileNotFoundError(f"checkpoint {folder}: missing {name}")
    try:
        load_model(model.policy, str(folder / "policy.safetensors"))
    except (RuntimeError, SafetensorError) as e:
        raise ValueError(f"{folder / 'policy.safetensors'} does not match this run's network: {str(e)[:200]}") from e
    model.policy.optimizer.load_state_dict(torch.load(folder / "optimizer.pt", weights_only=True))
    state = json.loads((folder / "state.json").read_text())
    model.num_timesteps = int(state["timesteps"])
    model._n_updates = int(state["updates"])
    return state


# -- validation -------------------------------------------------------------------------
def validate(cfg: SemExpTrainConfig, net) -> dict:
    """The deterministic policy on the evaluator's episodes of validation houses
    0..val_houses-1 (detector semantics, the environment's world): success and SPL."""
    from datagen.world.simulator import SimConfig, Simulator
    from navigator.agent.navigator import Navigator
    from navigator.agent.semexp import NetGoalPolicy
    from navigator.eval.episodes import SuiteConfig, load_suite_house, make_episodes
    from navigator.eval.runner import SENSOR, episode_seed, run_episode, world_navigator

    suite = SuiteConfig(world=cfg.env.world, split="val", num_houses=cfg.val_houses, episodes_per_house=cfg.val_episodes_per_house,
                        max_steps=cfg.env.max_steps)
    policy = NetGoalPolicy(net)
    records = []
    by_house: dict[int, list] = {}
    for spec in make_episodes(suite):
        by_house.setdefault(spec.house_seed, []).append(spec)
    for seed, specs in by_house.items():
        scene, td, gt = load_suite_house(suite, seed)
        for spec in specs:
            nav = Navigator(world_navigator(cfg.env.navigator, cfg.env.world), goal_policy=policy)
            sim = Simulator(scene, td, SimConfig(semantic_mode=SENSOR["detector"]), rng=np.random.default_rng(episode_seed(spec, "SemExp")))
            records.append(run_episode(nav, sim, spec, gt, suite))
    return {"episodes": len(records), "success": float(np.mean([r["success"] for r in records])),
            "spl": float(np.mean([r["spl"] for r in records]))}


# -- the run ----------------------------------------------------------------------------
def train(cfg: SemExpTrainConfig, resume: bool = False, progress: bool = True, houses=None) -> dict:
    """Train (or resume) into cfg.out; returns the final state (frames, timesteps, best val)."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm import tqdm

    from model.semexp_net import save_semexp_export
    from navigator.rl.policy import to_semexp_net

    torch.set_num_threads(cfg.torch_threads)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    ckpt = latest_checkpoint(out) if resume else None
    if resume and ckpt is None:
        raise FileNotFoundError(f"--resume: no checkpoint under {out / 'checkpoints'} (frames_<n>/)")
    if not resume and latest_checkpoint(out) is not None:
        raise FileExistsError(f"{out} holds checkpoints of a run: pass --resume to go on, or choose another out")
    state = {"frames": 0, "timesteps": 0, "updates": 0, "best_val_spl": -1.0, "val": []}
    venv_seed = cfg.seed
    if ckpt is not None:
        state = json.loads((ckpt / "state.json").read_text())
        check_resume_settings(cfg, state, ckpt)
        venv_seed = cfg.seed + int(state["frames"])
    venv = make_vec_env(cfg, venv_seed, houses)
    model = make_ppo(cfg, venv, str(out / "tb"))
    if ckpt is not None:
        state = load_checkpoint(model, ckpt)

    def export(tag: dict) -> None:
        net = to_semexp_net(model.policy)
        save_semexp_export(net, cfg.export_dir, {"frames": state["frames"], "timesteps": model.num_timesteps,
                                                  "trained_by": "distnav train-semexp", "env": asdict(cfg.env), **tag})

    class Budget(BaseCallback):
        """Counts frames, logs SPL and frames, checkpoints, validates; stops at total_frames."""

        def _on_training_start(self) -> None:
            self.bar = tqdm(total=cfg.total_frames, initial=state["frames"], unit="frame", desc="train-semexp",
                            disable=not progress, smoothing=0.05)
            self.next_ckpt = (state["frames"] // cfg.checkpoint_every_frames + 1) * cfg.checkpoint_every_frames
            self.next_val = (state["frames"] // cfg.val_every_frames + 1) * cfg.val_every_frames
            self.t0 = time.perf_counter()
            self.frames0 = state["frames"]

        def _on_step(self) -> bool:
            new = 0
            for info in self.locals["infos"]:
                new += int(info.get("frames", 0))
                if "spl" in info and "episode" in info:
                    self.logger.record_mean("rollout/spl", info["spl"])
            state["frames"] += new
            self.bar.update(new)
            self.logger.record("rollout/frames", state["frames"])
            self.logger.record("time/frames_per_s", (state["frames"] - self.frames0) / max(time.perf_counter() - self.t0, 1e-9))
            if state["frames"] >= self.next_val or state["frames"] >= cfg.total_frames:
                self.next_val += cfg.val_every_frames
                v = validate(cfg, to_semexp_net(model.policy))
                v.update(frames=state["frames"], timesteps=model.num_timesteps)
                state["val"].append(v)
                with open(out / "val.jsonl", "a") as f:
                    f.write(json.dumps(v) + "\n")
                self.logger.record("val/success", v["success"])
                self.logger.record("val/spl", v["spl"])
                if v["spl"] > state["best_val_spl"]:
                    state["best_val_spl"] = v["spl"]
                    export({"val": v})
            if state["frames"] >= self.next_ckpt or state["frames"] >= cfg.total_frames:
                self.next_ckpt += cfg.checkpoint_every_frames
                self._checkpoint()
            return state["frames"] < cfg.total_frames

        def _checkpoint(self) -> None:
            state.update(timesteps=model.num_timesteps, updates=model._n_updates, settings=cfg.run_settings())
            save_checkpoint(model, out / "checkpoints" / f"frames_{state['frames']}", state)
            prune_checkpoints(out, cfg.keep_checkpoints)  # after the new one is whole

        def _on_training_end(self) -> None:
            self.bar.close()

    if state["frames"] < cfg.total_frames:
        model.learn(total_timesteps=10**12, callback=Budget(), tb_log_name="ppo", reset_num_timesteps=ckpt is None,
                    progress_bar=False)
    venv.close()
    if not (Path(cfg.export_dir) / "config.json").is_file():  # no validation ran: the last policy
        export({"val": None})
    return {k: state[k] for k in ("frames", "timesteps", "updates", "best_val_spl")} | {"val": state["val"]}


def parser(prog: str | None = None):
    ap = stage_parser(__doc__, prog)
    d = SemExpTrainConfig()
    e = d.env
    ap.add_argument("--world", default=e.world, help=f"the world of the training and validation houses, one of {list(WORLDS)}")
    ap.add_argument("--houses", type=int | None, default=None, help="training houses 0..n-1 of the world (default: all)")
    ap.add_argument("--semantics", default=e.semantics, choices=["detector", "gt_map"],
                    help="the frames' semantics in training: the simulated detector, or the paper's -GT map")
    ap.add_argument("--success-reward", type=float, default=e.success_reward, help="reward at a successful STOP (SemExp's code: 0)")
    ap.add_argument("--out", default=d.out, help="folder of tb/, checkpoints/, val.jsonl, config.yaml")
    ap.add_argument("--export-dir", default=d.export_dir, help="the export of the best validation SPL (config.json + model.safetensors)")
    ap.add_argument("--total-frames", type=int, default=d.total_frames, help="budget in frames (low-level steps, all environments)")
    ap.add_argument("--n-envs", type=int, default=d.n_envs, help="environments, one worker process each")
    ap.add_argument("--vec-env", default=d.vec_env, choices=["subproc", "dummy"], help="worker processes, or all in this one")
    for name in ("n_steps", "batch_size", "n_epochs", "seed", "checkpoint_every_frames", "keep_checkpoints", "val_every_frames",
                 "val_houses", "val_episodes_per_house", "torch_threads"):
        ap.add_argument("--" + name.replace("_", "-"), type=int, default=getattr(d, name))
    for name in ("learning_rate", "gamma", "gae_lambda", "clip_range", "clip_range_vf", "ent_coef", "vf_coef", "max_grad_norm"):
        ap.add_argument("--" + name.replace("_", "-"), type=float, default=getattr(d, name))
    ap.add_argument("--resume", action="store_true", help="go on from the latest checkpoint under --out")
    return ap


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = parser(prog)
    a = ap.parse_args(argv)

    def build() -> SemExpTrainConfig:
        require(a.world in WORLDS, "world", a.world, f"unknown world {a.world!r}; expected one of {list(WORLDS)}")
        env = replace(SemExpEnvConfig(world=a.world or DEFAULT_WORLD), num_houses=a.houses, semantics=a.semantics,
                      success_reward=a.success_reward)
        keys = [k for k in asdict(SemExpTrainConfig()) if k != "env"]
        return SemExpTrainConfig(env=env, **{k: getattr(a, k) for k in keys if k in a})

    cfg = checked(ap, a, build)
    saved = a.clone()
    saved.resume = False
    save_config(ap, saved, Path(cfg.out) / "config.yaml")
    try:
        res = train(cfg, resume=a.resume)
    except (FileNotFoundError, FileExistsError, ValueError) as e:
        ap.error(str(e))
    print(json.dumps({k: v for k, v in res.items() if k != "val"}))
    print(f"[train-semexp] {res['frames']} frames -> {cfg.out}, export {cfg.export_dir}")


if __name__ == "__main__":
    main()
