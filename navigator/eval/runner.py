"""Running ObjectNav episodes: one episode (`run_episode`), and every method of a suite on
the episodes of one house (`run_house`, what an evaluation worker process does). The
suite driver, the command line and the report are in navigator/eval/evaluate.py.

Methods (table II of the paper): RandomExp, FrontierExp, Ours-PP, Ours-CF, Ours-DEF (the
door classifier is the world's door masks, an oracle) and Oracle (CF on the ground-truth
distance to the findable instances, what the model is trained to predict). Each runs with the simulated detector and, as the "-GT" rows, with ground-truth
semantics. Every method goes for the goal once it is on its map and calls STOP itself; an
episode ends at STOP or after max_steps (500). Success: STOP with the ground-truth geodesic
distance to the nearest goal object <= 1 m; SPL: success x l / max(l, p), l from
navigator/eval/episodes.py, p the length the agent walked. Every (method, episode) is seeded by
the episode and the method, so results do not depend on how houses are spread over workers.
"""

from __future__ import annotations

import math
import time
import zlib
from collections import defaultdict
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from datagen.explore.actions import STOP
from datagen.explore.frontier import near_frontier_mask
from datagen.explore.mapper import MapperConfig
from datagen.world.bins import distance_to_bins
from datagen.world.camera import Pose
from datagen.world.categories import target_index
from datagen.world.simulator import SimConfig, Simulator
from navigator.agent.distance import ModelDistance
from navigator.agent.navigator import Navigator, NavigatorConfig
from navigator.eval.episodes import EpisodeSpec, SuiteConfig, findable_distance_maps, load_house
from navigator.eval.oracles import OracleDistance, OracleDoorClassifier

# row label -> navigator strategy; "Ours-*" use the export, "Oracle" the ground truth
METHODS: dict[str, str] = {
    "RandomExp": "random", "FrontierExp": "frontier", "Ours-PP": "pp", "Ours-CF": "cf", "Ours-DEF": "def", "Oracle": "oracle",
}
SEMANTICS = ("detector", "gt")


def row_label(method: str, semantics: str) -> str:
    return method + ("-GT" if semantics == "gt" else "")


@dataclass(frozen=True)
class EvalConfig:
    export: str = "data/exports/default"
    out: str = "data/eval/default"
    suite: SuiteConfig = field(default_factory=SuiteConfig)
    methods: tuple[str, ...] = tuple(METHODS)
    semantics: tuple[str, ...] = SEMANTICS
    ablation: tuple[str, ...] = ()  # export folders: Ours-CF (detector) per export, table III
    workers: int = 2
    confusion_every_steps: int = 10  # table I: the prediction on B_exp against the GT
    figures: int = 2  # episodes with an MP4 + strip: the first episode of the first houses ...
    figure_episodes: tuple[int, ...] = ()  # ... or these episode ids
    figure_methods: tuple[str, ...] = ("Ours-CF",)  # row labels that get figures
    navigator: NavigatorConfig = field(default_factory=NavigatorConfig)

    def __post_init__(self) -> None:
        bad = [m for m in self.methods if m not in METHODS]
        if bad:
            raise ValueError(f"unknown method(s) {bad}; expected some of {list(METHODS)}")
        bad = [s for s in self.semantics if s not in SEMANTICS]
        if bad:
            raise ValueError(f"unknown semantics {bad}; expected some of {list(SEMANTICS)}")
        if self.workers < 1 or self.confusion_every_steps < 1 or self.figures < 0:
            raise ValueError("need workers >= 1, confusion_every_steps >= 1, figures >= 0")
        band, suite_band = self.navigator.mapper.semantic_band_m, MapperConfig().semantic_band_m
        if not np.allclose(band, suite_band):
            raise ValueError(
                f"the navigator's mapper records semantics in {band[0]:.2f}..{band[1]:.2f} m, but the suite's "
                f"findable goals and the training ground truth assume the default band "
                f"{suite_band[0]:.2f}..{suite_band[1]:.2f} m: episodes would target objects this map cannot show"
            )


def episode_seed(spec: EpisodeSpec, label: str) -> int:
    return zlib.crc32(f"{spec.episode_id}:{spec.house_seed}:{label}".encode())


@dataclass
class Runs:
    """One house's results: records, the navigation confusion per export, timing sums."""

    records: list[dict] = field(default_factory=list)
    confusion: dict[str, np.ndarray] = field(default_factory=dict)
    timing_s: dict[str, float] = field(default_factory=lambda: defaultdict(float))


def run_episode(nav: Navigator, sim: Simulator, spec: EpisodeSpec, gt: np.ndarray, suite: SuiteConfig,
                confusion: np.ndarray | None = None, confusion_every: int = 10, frames: list | None = None,
                target_gt: np.ndarray | None = None) -> dict:
    """One episode; returns its record (success, SPL, steps, path length, time). Success is
    judged on `gt` (every instance counts); table I's confusion compares the prediction
    with `target_gt` (default `gt`), the distance the model is trained to predict (to the
    findable instances)."""
    t0 = time.perf_counter()
    nav.reset(spec.goal)
    obs = sim.reset(Pose(*spec.start))
    td = sim.topdown
    path_m, steps, stopped = 0.0, 0, False
    prev = obs.pose
    oracle = OracleDistance(gt if target_gt is None else target_gt, td.grid) if confusion is not None else None
    trail: list[tuple[float, float]] = []
    while steps < suite.max_steps:
        action = nav.act(obs)
        steps += 1
        # table I: every confusion_every steps, on a prediction made in this step (the
        # network runs only on steps that choose a goal, not once the target is mapped)
        if confusion is not None and nav.prediction_step == steps - 1 and (steps - 1) % confusion_every == 0:
            _accumulate(confusion, nav, oracle)
        if frames is not None:
            frames.append(_frame(nav, obs, spec, trail))
        if action == STOP:
            stopped = True
            break
        obs = sim.step(action)
        path_m += math.hypot(obs.pose.x_m - prev.x_m, obs.pose.y_m - prev.y_m)
        prev = obs.pose
    r, c = td.grid.cell_index(np.array([obs.pose.x_m, obs.pose.y_m]))
    d_end = float(gt[target_index(spec.goal), r, c])
    success = bool(stopped and d_end <= suite.success_distance_m)
    shortest_m = spec.geodesic_m
    spl = success * shortest_m / max(shortest_m, path_m) if shortest_m > 0 else float(success)
    return {
        "episode_id": spec.episode_id, "house_seed": spec.house_seed, "goal": spec.goal, "success": success,
        "spl": float(spl), "steps": steps, "path_m": round(path_m, 3), "geodesic_m": shortest_m, "stopped": stopped,
        "final_distance_m": d_end if math.isfinite(d_end) else None, "collisions": nav.collisions,
        "seconds": round(time.perf_counter() - t0, 3),
    }


def _accumulate(confusion: np.ndarray, nav: Navigator, oracle: OracleDistance) -> None:
    """Add the prediction's bins on B_exp of the local map (all six targets) against the GT."""
    lm = nav.mapper.local_map
    mask = near_frontier_mask(lm[1], lm[0], nav.config.frontier_radius_m, nav.config.planner.cell_size_m)
    if not mask.any() or nav.mapper.local_origin_rc != nav.prediction_origin_rc:
        return
    true = distance_to_bins(oracle.crop(nav.mapper.local_grid), nav.prediction.partition_m)[:, mask]
    pred = nav.prediction.bins[:, mask]
    nb = confusion.shape[0]
    confusion += np.bincount(true.ravel().astype(np.int64) * nb + pred.ravel(), minlength=nb * nb).reshape(nb, nb)


def _frame(nav: Navigator, obs, spec: EpisodeSpec, trail: list):
    from navigator.eval.figures import StepFrame

    r0, c0 = nav.mapper.local_origin_rc
    rc = nav.mapper.agent_local_rc(obs.pose)
    trail.append((rc[0] + r0, rc[1] + c0))  # global map cells: the window may move
    path = np.asarray(trail, np.float32) - np.array([r0, c0], np.float32)
    if nav.mode in ("target", "stop"):
        tgt = np.argwhere(nav.target_mask())
        goal = tuple(int(v) for v in tgt[np.argmin(((tgt - np.array([rc[0] + r0, rc[1] + c0])) ** 2).sum(1))] - (r0, c0)) if len(tgt) else None
    else:
        goal = None if nav.goal_rc is None else (nav.goal_rc[0] - r0, nav.goal_rc[1] - c0)
    n = nav.mapper.config.local_size_cells
    if goal is not None and not (0 <= goal[0] < n and 0 <= goal[1] < n):
        goal = None
    dist = nav.goal_distance_local()
    return StepFrame(
        step=nav.step, rgb=obs.rgb, local_map=nav.mapper.local_map.copy(), agent_rc=(float(rc[0]), float(rc[1])),
        heading_deg=obs.pose.heading_deg, path_rc=path, goal_rc=goal, target_mapped=nav.mode in ("target", "stop"),
        distance_m=dist, goal_category=spec.goal, title=f"house {spec.house_seed}  {spec.goal}  step {nav.step}  {nav.mode}",
    )


# -- one house: every method on its episodes (runs in a worker process) ----------------------
_MODELS: dict[str, ModelDistance] = {}


def _init_worker() -> None:
    """One core per worker process: torch and OpenCV would each start a thread per core."""
    import cv2
    import torch

    torch.set_num_threads(1)
    cv2.setNumThreads(1)


def _model(export: str, bin_value: str) -> ModelDistance:
    key = f"{export}:{bin_value}"
    if key not in _MODELS:
        _MODELS[key] = ModelDistance.from_export(export, bin_value=bin_value)
    return _MODELS[key]


def jobs(cfg: EvalConfig) -> list[tuple[str, str, str, str | None]]:
    """(row label, strategy, semantics, export) of every run of the suite."""
    out = []
    for sem in cfg.semantics:
        for m in cfg.methods:
            export = cfg.export if m.startswith("Ours") else None
            out.append((row_label(m, sem), METHODS[m], sem, export))
    for folder in cfg.ablation:
        out.append((f"CF[{Path(folder).parent.name or Path(folder).name}]", "cf", "detector", folder))
    return out


def figure_name(label: str, spec: EpisodeSpec) -> str:
    """File stem of an episode's figures (figures/<stem>.mp4 and .png)."""
    return f"{label}_ep{spec.episode_id:03d}_{spec.goal.replace(' ', '-')}"


def run_house(cfg: EvalConfig, house_seed: int, episodes: list[EpisodeSpec], figure_ids: tuple[int, ...] = ()) -> Runs:
    scene, td, gt = load_house(house_seed)
    # the Oracle and table I use the distance to the findable instances, as the training data do
    target_gt = findable_distance_maps(cfg.suite, scene, td, gt)
    runs = Runs()
    doors = OracleDoorClassifier(td)
    for label, strategy, sem, export in jobs(cfg):
        ncfg = replace(cfg.navigator, strategy=strategy)
        if strategy == "oracle":
            nav = Navigator(ncfg, OracleDistance(target_gt, td.grid))
        elif export is not None:
            nav = Navigator(ncfg, _model(export, ncfg.bin_value), doors if strategy == "def" else None)
        else:
            nav = Navigator(ncfg)
        conf_key = export if export is not None and sem == "detector" else None
        for spec in episodes:
            figure = label in cfg.figure_methods and spec.episode_id in figure_ids
            rng = np.random.default_rng(episode_seed(spec, label))
            sim = Simulator(scene, td, SimConfig(semantic_mode=sem, render_rgb=figure), rng=rng)
            conf = None
            if conf_key is not None:
                nb = len(nav.distance.partition_m)
                conf = runs.confusion.setdefault(conf_key, np.zeros((nb, nb), np.int64))
            frames = [] if figure else None
            rec = run_episode(nav, sim, spec, gt, cfg.suite, conf, cfg.confusion_every_steps, frames, target_gt)
            rec.update(method=label, semantics=sem, strategy=strategy)
            runs.records.append(rec)
            if label == "Ours-CF":  # table IV
                for k, v in nav.timing_s.items():
                    runs.timing_s[f"{label}:{k}"] += v
                runs.timing_s[f"{label}:steps"] += rec["steps"]
                runs.timing_s[f"{label}:wall"] += rec["seconds"]
            if frames:
                _write_figures(Path(cfg.out) / "figures", figure_name(label, spec), frames)
    runs.timing_s = dict(runs.timing_s)
    return runs


def _write_figures(folder: Path, name: str, frames: list) -> None:
    from navigator.eval.figures import episode_strip, write_mp4

    write_mp4(frames, folder / f"{name}.mp4")
    episode_strip(frames, folder / f"{name}.png", count=4)
