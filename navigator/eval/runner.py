"""Running ObjectNav episodes: one episode (`run_episode`), and every method of a suite on
the episodes of one house (`iter_house`, what an evaluation worker does: one EpisodeResult
per run as it ends; `run_house` sums them). The suite driver and its command line are in
navigator/eval/evaluate.py, the records file in navigator/eval/records.py.

Methods (table II of the paper): RandomExp, FrontierExp, Ours-PP, Ours-CF, Ours-DEF (the
door classifier is the world's door masks, an oracle) and Oracle (CF on the ground-truth
distance to the findable instances, what the model is trained to predict). Each runs with the simulated detector and, as the "-GT" rows, as the paper defines them:
the map inside the explored area replaced by the ground-truth semantic map
(`SEMANTICS`: "gt_map"); "-GTsensor" rows feed ground-truth per-pixel labels through the
mapper instead ("gt"). Every method goes for the goal once it is on its map and calls STOP itself; an
episode ends at STOP or after max_steps (500). Success: STOP with the ground-truth geodesic
distance to the nearest goal object <= 1 m; SPL: success x l / max(l, p), l from
navigator/eval/episodes.py, p the length the agent walked (both, and tables I and IV, are
measures in navigator/eval/metrics.py fed from the navigator's step records). Every (method, episode) is seeded by
the episode and the method, so results do not depend on how houses are spread over workers,
nor on which runs an interrupted evaluation had already done.
"""

from __future__ import annotations

import math
import time
import zlib
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from functools import cache, lru_cache
from pathlib import Path

import numpy as np

from datagen.explore.mapper import MapperConfig
from datagen.spec import STOP
from datagen.stage_cli import require
from datagen.world.camera import Pose
from datagen.world.scan_dir import scan_map_cells
from datagen.world.simulator import SimConfig, Simulator
from datagen.world.topdown import TopDownMaps
from datagen.world.worlds import global_map_cells
from navigator.agent.config import NavigatorConfig
from navigator.agent.distance import CompletionDistance, ModelDistance
from navigator.agent.doors import LearnedDoorClassifier
from navigator.agent.navigator import Navigator
from navigator.agent.semexp import LearnedGoalPolicy
from navigator.eval.episodes import EpisodeSpec, SuiteConfig, findable_distance_maps, load_suite_house
from navigator.eval.figures import step_frame
from navigator.eval.metrics import SPL, DistanceConfusion, Episode, StepTiming, Success
from navigator.eval.oracles import OracleDistance, OracleDoorClassifier, OracleSemanticMap

# row label -> navigator strategy; "Ours-*" use the export, "Oracle" the ground truth
METHODS: dict[str, str] = {
    "RandomExp": "random", "FrontierExp": "frontier", "Ours-PP": "pp", "Ours-CF": "cf", "Ours-DEF": "def", "Oracle": "oracle",
    "Ours-DEF-oracle": "def",  # DEF with the world's door masks, beside Ours-DEF's learned classifier
    "SSCExp": "cf",  # CF on the distance to the completed map's goal cells (--ssc-export; distance.CompletionDistance)
    "SemExp": "semexp",  # SemExp's PPO global policy (--semexp-export; navigator/agent/semexp.py)
}
# the rows of table II by default; Ours-DEF-oracle is asked for beside a learned --door-export,
# SSCExp with a scene-completion export, SemExp with a policy export
DEFAULT_METHODS = tuple(m for m in METHODS if m not in ("Ours-DEF-oracle", "SSCExp", "SemExp"))
# The semantics of a row: "detector" (the simulated detector's frames), "gt_map" (the paper's
# "-GT": the map inside the explored area is the ground-truth semantic map,
# oracles.OracleSemanticMap, on ground-truth frames) and "gt" (ground-truth per-pixel labels
# through the mapper, obstacles and explored area from depth: "-GTsensor"; distnav's "-GT"
# before issue 22, recorded as "gt" in older runs).
SEMANTICS = ("detector", "gt_map", "gt")
ROW_SUFFIX = {"detector": "", "gt_map": "-GT", "gt": "-GTsensor"}
SENSOR = {"detector": "detector", "gt_map": "gt", "gt": "gt"}  # the simulator's semantic_mode


def row_label(method: str, semantics: str) -> str:
    return method + ROW_SUFFIX[semantics]


@dataclass(frozen=True)
class EvalConfig:
    export: str = "data/exports/mp3d"  # the tracked export of the default world (data/exports/mp3d/TRAINING.md)
    out: str = "data/eval/default"
    suite: SuiteConfig = field(default_factory=SuiteConfig)
    methods: tuple[str, ...] = DEFAULT_METHODS
    semantics: tuple[str, ...] = ("detector", "gt_map")  # table II: each method, and its -GT row
    ablation: tuple[str, ...] = ()  # export folders: Ours-CF (detector) per export, table III
    workers: int = 2
    confusion_every_steps: int = 10  # table I: the prediction on B_exp against the GT
    figures: int = 2  # episodes with an MP4 + strip: the first episode of the first houses ...
    figure_episodes: tuple[int, ...] = ()  # ... or these episode ids
    figure_methods: tuple[str, ...] = ("Ours-CF",)  # row labels that get figures
    navigator: NavigatorConfig = field(default_factory=NavigatorConfig)
    door_export: str = ""  # a `distnav train-doors` export: Ours-DEF's door classifier (empty: the door masks)
    ssc_export: str = ""  # a `distnav train-ssc` export: the SSCExp rows' scene completion
    semexp_export: str = ""  # a `distnav train-semexp` export: the SemExp rows' global policy

    def __post_init__(self) -> None:
        bad = [m for m in self.methods if m not in METHODS]
        if bad:
            raise ValueError(f"unknown method(s) {bad}; expected some of {list(METHODS)}")
        if "Ours-DEF-oracle" in self.methods and not self.door_export:
            raise ValueError("Ours-DEF-oracle compares the door masks with a learned classifier: give --door-export "
                             "(without one, Ours-DEF runs the door masks already)")
        if self.door_export and "Ours-DEF" not in self.methods:
            raise ValueError(f"--door-export {self.door_export} is Ours-DEF's classifier, but Ours-DEF is not among the methods")
        if "SSCExp" in self.methods and not self.ssc_export:
            raise ValueError("--methods SSCExp needs --ssc-export (a distnav train-ssc export)")
        if "SemExp" in self.methods and not self.semexp_export:
            raise ValueError("--methods SemExp needs --semexp-export (a distnav train-semexp export)")
        bad = [s for s in self.semantics if s not in SEMANTICS]
        if bad:
            raise ValueError(f"unknown semantics {bad}; expected some of {list(SEMANTICS)}")
        for name, flag, low in (("workers", "--workers", 1), ("confusion_every_steps", "confusion_every_steps", 1),
                                ("figures", "--figures", 0)):
            value = getattr(self, name)
            require(isinstance(value, int) and not isinstance(value, bool) and value >= low, name, value,
                    f"{name} ({flag}) must be an integer >= {low}, got {value!r}")
        band, suite_band = self.navigator.mapper.semantic_band_m, MapperConfig().semantic_band_m
        if not np.allclose(band, suite_band):
            raise ValueError(
                f"the navigator's mapper records semantics in {band[0]:.2f}..{band[1]:.2f} m, but the suite's "
                f"findable goals and the training ground truth assume the default band "
                f"{suite_band[0]:.2f}..{suite_band[1]:.2f} m: episodes would target objects this map cannot show"
            )


def world_navigator(ncfg: NavigatorConfig, world: str, td: TopDownMaps | None = None) -> NavigatorConfig:
    """`ncfg` with a global map at least as large as world `world` gives its agent
    (HouseConfig.global_map_cells, datagen/world/worlds.py); with `td`, a scan floor's maps,
    one that holds that floor from any start (datagen/world/scan_dir.py), as the data had."""
    need = global_map_cells(world) if td is None else scan_map_cells(td)
    if ncfg.mapper.global_size_cells >= need:
        return ncfg
    return replace(ncfg, mapper=replace(ncfg.mapper, global_size_cells=need))


def episode_seed(spec: EpisodeSpec, label: str) -> int:
    """A run's seed (the detector's noise): by episode and row; Ours-DEF-oracle shares its
    Ours-DEF twin's, so that the two differ by their door classifier alone."""
    label = label.replace("Ours-DEF-oracle", "Ours-DEF")
    return zlib.crc32(f"{spec.episode_id}:{spec.house_seed}:{label}".encode())


@dataclass(frozen=True)
class EpisodeResult:
    """One finished episode run (one row of the suite on one episode), all that the report
    needs of it: the record, its table I counts and its table IV sums. The unit that a
    worker streams back and that the records file (navigator/eval/records.py) stores."""

    record: dict  # run_episode's record with "method", "semantics", "strategy"
    confusion_key: str | None = None  # the export whose table I the counts belong to
    confusion: np.ndarray | None = None  # (n_b, n_b) counts, rows the true bin
    timing_ms: dict[str, float] = field(default_factory=dict)  # "<row>:<stage>", "<row>:steps", "<row>:wall"

    @property
    def key(self) -> tuple[str, int]:
        """(row label, episode id): what identifies the run within a suite."""
        return str(self.record["method"]), int(self.record["episode_id"])


@dataclass
class Runs:
    """Results of episode runs: records, the navigation confusion per export (table I), and
    table IV's sums: "<row>:<stage>" milliseconds (metrics.StepTiming), "<row>:steps" and
    "<row>:wall" (the episodes' wall-clock milliseconds)."""

    records: list[dict] = field(default_factory=list)
    confusion: dict[str, np.ndarray] = field(default_factory=dict)
    timing_ms: dict[str, float] = field(default_factory=lambda: defaultdict(float))

    def add(self, result: EpisodeResult) -> None:
        self.records.append(result.record)
        if result.confusion_key is not None and result.confusion is not None:
            self.confusion[result.confusion_key] = self.confusion.get(result.confusion_key, 0) + result.confusion
        for k, v in result.timing_ms.items():
            self.timing_ms[k] = self.timing_ms.get(k, 0.0) + v

    @classmethod
    def of(cls, results) -> Runs:
        """The sum of `results`, records sorted by (row, episode id): the same whatever
        order the results came in."""
        runs = cls()
        for r in sorted(results, key=lambda r: r.key):
            runs.add(r)
        runs.timing_ms = dict(runs.timing_ms)
        return runs


def run_episode(nav: Navigator, sim: Simulator, spec: EpisodeSpec, gt: np.ndarray, suite: SuiteConfig, *,
                confusion: DistanceConfusion | None = None, frames: list | None = None,
                target_gt: np.ndarray | None = None, timing: StepTiming | None = None) -> dict:
    """One episode; returns its record (success, SPL, steps, path length, time). The loop
    drives `nav` through reset(goal) / act(obs) and reads nothing of it but `nav.record`
    (navigator/agent/record.py), which feeds the measures (navigator/eval/metrics.py):
    Success and SPL judged on `gt` (every instance counts), and, where given, table I's
    `confusion` against `target_gt` (default `gt`; the distance the model is trained to
    predict, to the findable instances) and table IV's `timing`. `frames` collects a
    figures.StepFrame per step."""
    t0 = time.perf_counter()
    nav.reset(spec.goal)
    obs = sim.reset(Pose(*spec.start))
    success = Success(suite.success_distance_m)
    spl = SPL(success)
    measures = [m for m in (success, spl, confusion, timing) if m is not None]
    episode = Episode(spec, obs.pose, gt, sim.topdown.grid, target_gt)
    for m in measures:
        m.reset(episode)
    steps, collisions = 0, 0
    trail: list[tuple[float, float]] = []  # global map cells: the window may move
    scan, _, floor = spec.scene.rpartition("#")
    where = f"scan {Path(scan).name}#{floor}" if spec.scene else f"house {spec.house_seed}"  # the figures' titles
    while steps < suite.max_steps:
        action = nav.act(obs)
        rec = nav.record
        if rec is None or rec.action != action:
            raise RuntimeError(f"the navigator's record does not describe the action {action} it returned: {rec!r:.80}")
        steps, collisions = steps + 1, rec.collisions
        if frames is not None:
            trail.append(rec.agent_global_rc)
            title = f"{where}  {spec.goal}  step {rec.step + 1}  {rec.mode}"
            frames.append(step_frame(rec, obs.rgb, trail, title))
        if action != STOP:
            obs = sim.step(action)
        for m in measures:
            m.update(rec, obs.pose)
        if action == STOP:
            break
    d_end = success.final_distance_m
    return {
        "episode_id": spec.episode_id, "house_seed": spec.house_seed, "goal": spec.goal, "success": success.compute(),
        "spl": spl.compute(), "steps": steps, "path_m": round(spl.path_m, 3), "geodesic_m": spec.geodesic_m,
        "stopped": success.stopped, "final_distance_m": d_end if math.isfinite(d_end) else None, "collisions": collisions,
        "seconds": round(time.perf_counter() - t0, 3), **({"scene": spec.scene} if spec.scene else {}),
    }


# -- one house: every method on its episodes (runs in a worker process) ----------------------
def _init_worker() -> None:
    """One core per worker process: torch and OpenCV would each start a thread per core."""
    import cv2
    import torch

    torch.set_num_threads(1)
    cv2.setNumThreads(1)


# the learned models of a worker, each loaded once
_completion = lru_cache(maxsize=None)(CompletionDistance.from_export)
_door_model = lru_cache(maxsize=None)(LearnedDoorClassifier)
_goal_policy = lru_cache(maxsize=None)(LearnedGoalPolicy)


@cache
def _model(export: str, bin_value: str, far_min_prob: float | None = None) -> ModelDistance:
    return ModelDistance.from_export(export, bin_value=bin_value, far_min_prob=far_min_prob)


def jobs(cfg: EvalConfig) -> list[tuple[str, str, str, str | None]]:
    """(row label, strategy, semantics, export) of every run of the suite."""
    out = []
    for sem in cfg.semantics:
        for m in cfg.methods:
            export = {"SSCExp": cfg.ssc_export, "SemExp": cfg.semexp_export}.get(m, cfg.export if m.startswith("Ours") else None)
            out.append((row_label(m, sem), METHODS[m], sem, export))
    for folder in cfg.ablation:
        out.append((f"CF[{Path(folder).parent.name or Path(folder).name}]", "cf", "detector", folder))
    return out


def figure_name(label: str, spec: EpisodeSpec) -> str:
    """File stem of an episode's figures (figures/<stem>.mp4 and .png)."""
    return f"{label}_ep{spec.episode_id:03d}_{spec.goal.replace(' ', '-')}"


def iter_house(cfg: EvalConfig, house_seed: int, episodes: list[EpisodeSpec], figure_ids: tuple[int, ...] = (),
               skip: frozenset[tuple[str, int]] = frozenset()) -> Iterator[EpisodeResult]:
    """Every row of the suite on `episodes` (all of house `house_seed`), one EpisodeResult
    as each run ends (its figures, if any, written first); runs whose (row, episode id) is
    in `skip` are left out. Each run is seeded by its episode and row alone and the
    navigator is reset for every episode, so a run's result does not depend on which
    other runs were done before it."""
    todo = [(job, spec) for job in jobs(cfg) for spec in episodes if (job[0], spec.episode_id) not in skip]
    if not todo:
        return
    scene, td, gt = load_suite_house(cfg.suite, house_seed)  # the suite's world or scans, as its episodes
    # the Oracle and table I use the distance to the findable instances, as the training data do
    target_gt = findable_distance_maps(cfg.suite, scene, td, gt)
    doors = OracleDoorClassifier(td)
    learned = _door_model(cfg.door_export) if cfg.door_export else None  # EvalConfig: Ours-DEF runs
    truth_map = OracleSemanticMap(td)
    row = None
    for (label, strategy, sem, export), spec in todo:
        ncfg = world_navigator(replace(cfg.navigator, strategy=strategy), cfg.suite.world, td if cfg.suite.scenes_dir else None)
        if label != row:  # one navigator per row, reset for each of its episodes
            row = label
            if strategy == "oracle":
                source = OracleDistance(target_gt, td.grid)
            elif label.startswith("SSCExp"):
                source = _completion(export)
            elif strategy == "semexp":
                source = None
            else:
                source = _model(export, ncfg.bin_value, ncfg.far_min_prob) if export is not None else None
            # Ours-DEF's rows take the learned classifier when there is one (it reads RGB), the rest the masks
            needs_rgb = learned is not None and label.startswith("Ours-DEF") and not label.startswith("Ours-DEF-oracle")
            door = learned if needs_rgb else doors
            nav = Navigator(ncfg, source, door if strategy == "def" else None, truth_map if sem == "gt_map" else None,
                            _goal_policy(export) if strategy == "semexp" else None)
        conf_key = export if export is not None and sem == "detector" and label.startswith(("Ours", "CF[")) else None
        figure = label in cfg.figure_methods and spec.episode_id in figure_ids
        rng = np.random.default_rng(episode_seed(spec, label))
        sim = Simulator(scene, td, SimConfig(semantic_mode=SENSOR[sem], render_rgb=figure or needs_rgb), rng=rng)
        conf = None if conf_key is None else DistanceConfusion(len(source.partition_m), cfg.confusion_every_steps, ncfg.frontier_radius_m)
        timing = StepTiming() if label == "Ours-CF" else None  # table IV
        frames = [] if figure else None
        rec = run_episode(nav, sim, spec, gt, cfg.suite, confusion=conf, frames=frames, target_gt=target_gt, timing=timing)
        rec.update(method=label, semantics=sem, strategy=strategy)
        sums: dict[str, float] = {}
        if timing is not None:
            sums = {f"{label}:{k}": float(v) for k, v in timing.compute().items()}
            sums[f"{label}:wall"] = 1000.0 * rec["seconds"]
        if frames:
            _write_figures(Path(cfg.out) / "figures", figure_name(label, spec), frames)
        yield EpisodeResult(rec, conf_key if conf is not None else None, None if conf is None else conf.compute(), sums)


def run_house(cfg: EvalConfig, house_seed: int, episodes: list[EpisodeSpec], figure_ids: tuple[int, ...] = ()) -> Runs:
    """Every row of the suite on the episodes of one house, summed (see iter_house)."""
    return Runs.of(iter_house(cfg, house_seed, episodes, figure_ids))


def _write_figures(folder: Path, name: str, frames: list) -> None:
    from navigator.eval.figures import episode_strip, write_mp4

    write_mp4(frames, folder / f"{name}.mp4")
    episode_strip(frames, folder / f"{name}.png", count=4)
