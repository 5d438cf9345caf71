"""The ObjectNav episode list of an evaluation suite: fixed, seeded, the same for every method.

An episode is a test house of the suite's world (`world`, a name of datagen/world/worlds.py;
seeds disjoint from training and validation), a goal category with a findable instance on
its floor, reachable, and a start pose: a random traversable cell at least
`min_start_margin_m` (geodesic) outside the success region, i.e. at geodesic distance
>= success_distance_m + min_start_margin_m from the nearest goal object (Habitat's
ObjectNav episodes start at least 1 m from the goal's success region too), with a uniform
random heading.

Findable: the object reaches at least `min_band_overlap_m` (0.1 m) into the mapper's
semantic band (0.25 m to camera height + 0.01 m, DESIGN.md): a SemExp-style map never
records the plants on a 0.9 m kitchen counter or a tv hung above 0.89 m, so no method can
know it has found them. They still count for success (stopping by one is a success), but
an episode needs a findable instance, and l is measured to the nearest findable one.

Goals cycle through the six categories (the next one present in the house), so every
column of table II gets episodes. House i of a split starts the cycle at
(i * episodes_per_house) mod 6, where it would stand had every earlier house every category:
a house's episodes depend on the house and the suite's settings alone, never on which other
houses the suite holds, so the suites of disjoint house ranges concatenate into the suite of
their union (`distnav merge`).

Episode ids are unique across suites and splits: `episode_id = house_seed * 100 + k`, k the
episode's index within its house (so episodes_per_house <= 100). The same house, index and
settings give the same episode, hence the same id, in every suite that holds it. The ids
do not name the world: two worlds' houses of one seed share ids, and it is the suite's
settings (its `world` among them, in every run's identity) that keep their runs from
resuming or merging into each other.

SPL's shortest path l is the geodesic distance from the start to the success region of the
findable instances: d(start) - success_distance_m, with d the ground-truth distance
(datagen/world/geodesic.py) to them.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from datagen.explore.mapper import MapperConfig
from datagen.spec import SPEC
from datagen.stage_cli import check_field_types, require
from datagen.world.categories import TARGET_CATEGORIES
from datagen.world.geodesic import findable_distance_maps as findable_gt
from datagen.world.geodesic import findable_ids, target_distance_maps
from datagen.world.houses import SPLIT_SEEDS, generate_house_with_topdown, house_seed
from datagen.world.scan_dir import check_floor, load_scan_floor, scan_floors
from datagen.world.scene import Scene
from datagen.world.topdown import TopDownMaps, compute_topdown
from datagen.world.worlds import DEFAULT_WORLD, PRE_WORLD_RECORDS, WORLDS, unknown_world, world_config

MAX_EPISODES_PER_HOUSE = 100  # episode_id = house_seed * 100 + index in the house


def episode_id(house_seed: int, index: int) -> int:
    """The id of episode `index` (0-based, within its house) of house `house_seed`."""
    if not 0 <= index < MAX_EPISODES_PER_HOUSE:
        raise ValueError(f"episode index {index} is outside 0..{MAX_EPISODES_PER_HOUSE - 1}")
    return int(house_seed) * MAX_EPISODES_PER_HOUSE + index


@dataclass(frozen=True)
class SuiteConfig:
    world: str = DEFAULT_WORLD  # the named world (datagen/world/worlds.py) whose houses the suite uses
    split: str = "test"
    first_house: int = 0
    # x episodes_per_house = 60 episodes, several in every column of table II; None: 20, or
    # with scenes_dir every scan floor from first_house on
    num_houses: int | None = None
    episodes_per_house: int = 3
    seed: int = 0
    success_distance_m: float = SPEC.agent.success_distance_m
    min_start_margin_m: float = 1.0
    max_steps: int = SPEC.agent.max_steps
    min_band_overlap_m: float = 0.1  # a findable goal object reaches this far into the semantic band
    # A directory of scans (datagen/world/scan_dir.py) whose floors are the suite's houses
    # instead of the world's: house key i is floor i of scan_floors(scenes_dir). Empty: the
    # procedural houses of `world` and `split`.
    scenes_dir: str = ""

    def __post_init__(self) -> None:
        check_field_types(self)  # FieldError naming the field: a bool is no int, NaN no number
        require(self.world in WORLDS, "world", self.world, unknown_world(self.world, "--world"))
        require(not self.scenes_dir or self.world == DEFAULT_WORLD, "world", self.world,
                f"world names the procedural houses; with scenes_dir ({self.scenes_dir}) leave it at {DEFAULT_WORLD!r}, got {self.world!r}")
        floors = len(scan_floors(self.scenes_dir)) if self.scenes_dir else 0  # the directory listed once
        if self.num_houses is None:  # resolved here, so that a run records the number
            object.__setattr__(self, "num_houses", max(1, floors - self.first_house) if self.scenes_dir else 20)
        require(self.split in SPLIT_SEEDS, "split", self.split, f"unknown split {self.split!r}; expected one of {list(SPLIT_SEEDS)}")
        require(self.split != "train", "split", self.split,
                "episodes on training houses would not measure unseen environments; use 'test' or 'val'")
        for name, flag, low in (("first_house", "--first-house", 0), ("num_houses", "--houses", 1),
                                ("episodes_per_house", "--episodes-per-house", 1), ("max_steps", "--max-steps", 1),
                                ("seed", "--seed", 0)):
            value = getattr(self, name)
            require(value >= low, name, value, f"{name} ({flag}) must be >= {low}, got {value}")
        require(self.seed < 2**63, "seed", self.seed, f"seed (--seed) must be < 2**63, got {self.seed}")
        if self.scenes_dir:
            last = self.first_house + self.num_houses - 1
            require(last < floors, "num_houses", self.num_houses,
                    f"floors {self.first_house}..{last} (--first-house, --houses) exceed the {floors} scan floors in {self.scenes_dir}")
        require(self.episodes_per_house <= MAX_EPISODES_PER_HOUSE, "episodes_per_house", self.episodes_per_house,
                f"episodes_per_house (--episodes-per-house) must be <= {MAX_EPISODES_PER_HOUSE} (episode ids are house_seed * "
                f"{MAX_EPISODES_PER_HOUSE} + index), got {self.episodes_per_house}")
        require(self.success_distance_m > 0, "success_distance_m", self.success_distance_m,
                f"success_distance_m must be > 0, got {self.success_distance_m}")
        for name in ("min_start_margin_m", "min_band_overlap_m"):
            value = getattr(self, name)
            require(value >= 0, name, value, f"{name} must be >= 0, got {value}")


@dataclass(frozen=True)
class EpisodeSpec:
    episode_id: int
    house_seed: int
    goal: str
    start: tuple[float, float, float]  # x_m, y_m, heading_deg
    geodesic_m: float  # l of SPL: start to the success region
    scene: str = ""  # on a scan floor: "<scan path>#<floor>" (house_seed is then the floor's key)

    @classmethod
    def from_json(cls, d: dict) -> EpisodeSpec:
        return cls(int(d["episode_id"]), int(d["house_seed"]), str(d["goal"]), tuple(float(v) for v in d["start"]),
                   float(d["geodesic_m"]), str(d.get("scene", "")))

    def to_json(self) -> dict:
        """As written to episodes.json and records ("scene" only on scan floors)."""
        d = asdict(self)
        if not self.scene:
            d.pop("scene")
        return d


def house_key(cfg: SuiteConfig, index: int) -> int:
    """The key of house `index` of the suite: its procedural seed, or on scans the floor's
    index in scan_floors(scenes_dir)."""
    return cfg.first_house + index if cfg.scenes_dir else house_seed(cfg.split, cfg.first_house + index)


def scene_label(cfg: SuiteConfig, key: int) -> str:
    """"<scan path>#<floor>" of a scan suite's house key; "" for procedural houses."""
    if not cfg.scenes_dir:
        return ""
    path, floor = scan_floors(cfg.scenes_dir)[key]
    return f"{path}#{floor}"


def load_suite_house(cfg: SuiteConfig, key: int) -> tuple[Scene, TopDownMaps, np.ndarray]:
    """Scene, top-down maps and ground truth of the suite's house `key` (`house_key`)."""
    if not cfg.scenes_dir:
        return load_house(key, cfg.world)
    scene = load_scan_floor(*scan_floors(cfg.scenes_dir)[key])
    td = compute_topdown(scene)
    return scene, td, target_distance_maps(scene, td)


def load_house(seed: int, world: str = DEFAULT_WORLD) -> tuple[Scene, TopDownMaps, np.ndarray]:
    """Scene, top-down maps and the (6, H, W) ground-truth distance of the procedural house
    `seed` of the named world `world` (datagen/world/worlds.py)."""
    scene, td = generate_house_with_topdown(seed, world_config(world))
    return scene, td, target_distance_maps(scene, td)


def findable(scene: Scene, category: str, min_band_overlap_m: float, mapper: MapperConfig | None = None) -> list[int]:
    """Object ids of `category` that reach >= min_band_overlap_m into the semantic band."""
    return findable_ids(scene, category, (mapper or MapperConfig()).semantic_band_m, min_band_overlap_m)


def findable_distance_maps(cfg: SuiteConfig, scene: Scene, td: TopDownMaps, gt: np.ndarray) -> np.ndarray:
    """(6, H, W) ground-truth distance to the findable instances of each target (and what
    they stand on, as datagen.world.geodesic.target_sources); inf where a category has none. A
    category whose instances are all findable keeps its row of `gt`."""
    return findable_gt(scene, td, MapperConfig().semantic_band_m, cfg.min_band_overlap_m, gt)


def first_goal(cfg: SuiteConfig, index: int) -> int:
    """Where house `index` of the suite starts the goal cycle: (split index * episodes
    per house) mod 6, the same in every suite that holds the house."""
    return (cfg.first_house + index) * cfg.episodes_per_house % len(TARGET_CATEGORIES)


def start_mask(near: np.ndarray, gt: np.ndarray, traversable: np.ndarray, min_d_m: float) -> np.ndarray:
    """(6, H, W): the cells an episode of each target may start on: traversable, outside the
    success region of every instance (`gt`, the distance to any) and at least min_d_m from a
    findable one (`near`, see findable_distance_maps). The suite's rule and the SemExp
    training environment's (navigator/rl/env.py)."""
    return np.isfinite(near) & (near >= min_d_m) & (gt >= min_d_m) & traversable[None]


def house_episodes(cfg: SuiteConfig, index: int, scene: Scene, td: TopDownMaps, gt: np.ndarray) -> list[EpisodeSpec]:
    """The episodes of house `index` of the suite (`gt`: its ground-truth distance to every
    instance); goals cycle from `first_goal(cfg, index)` on."""
    seed = house_key(cfg, index)
    where = scene_label(cfg, seed)
    next_goal = first_goal(cfg, index)
    rng = np.random.default_rng([cfg.seed, seed])
    free = np.argwhere(td.traversable)
    min_d = cfg.success_distance_m + cfg.min_start_margin_m
    near = findable_distance_maps(cfg, scene, td, gt)
    start_ok = start_mask(near, gt, td.traversable, min_d)
    usable = [t for t in range(len(TARGET_CATEGORIES)) if start_ok[t].any()]
    out: list[EpisodeSpec] = []
    if not usable:
        return out
    for k in range(cfg.episodes_per_house):
        n_t = len(TARGET_CATEGORIES)
        t = next(c for c in ((next_goal + j) % n_t for j in range(n_t)) if c in usable)
        next_goal = (t + 1) % n_t
        d = near[t][free[:, 0], free[:, 1]]
        ok = np.flatnonzero(start_ok[t][free[:, 0], free[:, 1]])
        i = ok[rng.integers(len(ok))]
        x, y = td.grid.cell_center_m(*free[i])
        heading = float(rng.uniform(0.0, 360.0))
        out.append(EpisodeSpec(episode_id(seed, k), seed, TARGET_CATEGORIES[t], (float(x), float(y), heading),
                               float(d[i]) - cfg.success_distance_m, where))
    return out


def make_episodes(cfg: SuiteConfig) -> list[EpisodeSpec]:
    """The suite's episodes, house by house (a house without a usable goal has none)."""
    episodes: list[EpisodeSpec] = []
    for i in range(cfg.num_houses):
        key = house_key(cfg, i)
        scene, td, gt = load_suite_house(cfg, key)
        if cfg.scenes_dir:  # a misread scan or a floor with nothing to find says so here
            check = check_floor(scene, td, gt, min_band_overlap_m=cfg.min_band_overlap_m)
            for w in [*scene.meta.get("import_warnings", []), *check.warnings]:
                print(f"[eval] {scene_label(cfg, key)}: warning: {w}", file=sys.stderr)
        episodes += house_episodes(cfg, i, scene, td, gt)
    return episodes


def save_episodes(path: Path, cfg: SuiteConfig, episodes: list[EpisodeSpec]) -> Path:
    """Write the episode list (through a temporary file and a rename: whole or absent)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps({"suite": asdict(cfg), "episodes": [e.to_json() for e in episodes]}, indent=1))
    os.replace(tmp, path)
    return path


def recorded_suite(suite: dict) -> dict:
    """A recorded suite's settings (an episode list's, a records file's) with its world named:
    one written before worlds had names scored the small world's houses (PRE_WORLD_RECORDS),
    whatever DEFAULT_WORLD is now."""
    return {"world": PRE_WORLD_RECORDS, **suite}


def load_episodes(path: Path) -> tuple[SuiteConfig, list[EpisodeSpec]]:
    try:
        raw = json.loads(Path(path).read_text())
        return SuiteConfig(**recorded_suite(raw["suite"])), [EpisodeSpec.from_json(e) for e in raw["episodes"]]
    except (OSError, KeyError, TypeError, ValueError) as e:
        raise ValueError(f"episode list {path}: {e}") from e
