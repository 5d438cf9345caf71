"""Procedural houses, every named world's generator (datagen/world/worlds.py): seeded, one floor, no download.

    python -m datagen.world.draw --split train --index 0     # draw one (see datagen/world/draw.py)

`generate_house(seed)` makes a floor plan (datagen/world/layout.py), builds walls with door and
passage openings, furnishes every room by its type (datagen/world/furnish.py) and checks the
result: the traversable floor is one connected piece that reaches every room, and at
least `min_targets` of the 6 target categories are present. A house that fails is
refurnished (or re-planned) from the same generator stream, so a seed always gives the
same house. Train, validation and test houses come from disjoint seed ranges.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from datagen.spec import SPEC
from datagen.world.categories import LABEL_CEILING, LABEL_FLOOR, LABEL_WALL, TARGET_CATEGORIES
from datagen.world.furnish import FurnishConfig, furnish_room
from datagen.world.furnish_mp3d import furnish_rooms
from datagen.world.furniture import build as build_object
from datagen.world.geodesic import is_reachable, target_sources
from datagen.world.geometry import MeshBuilder
from datagen.world.layout import Plan, PlanConfig, make_plan
from datagen.world.outline import OutlineConfig
from datagen.world.placement import RoomPlacer
from datagen.world.scene import Door, Room, Scene, SceneObject
from datagen.world.topdown import TopDownConfig, TopDownMaps, compute_topdown
from datagen.world.zoning import make_zoned_plan

GENERATOR_VERSION = "3"
# Disjoint seed ranges per split: house i of a split has seed start + i.
SPLIT_SEEDS: dict[str, tuple[int, int]] = {
    "train": (0, 1_000_000),
    "val": (1_000_000, 1_100_000),
    "test": (1_100_000, 1_200_000),
}


@dataclass(frozen=True)
class HouseConfig:
    """One world of the procedural generator (datagen/world/worlds.py names them).

    `outline` None: the small world's plans (datagen/world/layout.py, one rectangle);
    given: zoned plans with rect, L, U and T outlines (datagen/world/zoning.py), which read
    of `plan` the room counts, the extent, the corridor, wall, door and passage sizes and
    the passage and loop probabilities (the room shapes are theirs). A house of any world
    but `small` records in its meta `world` (the name), `outline` (its kind), `room_types`
    and `room_zones` ("pub", "svc", "priv"; "" in unzoned plans), one per room."""

    plan: PlanConfig = field(default_factory=PlanConfig)
    furnish: FurnishConfig = field(default_factory=FurnishConfig)
    topdown: TopDownConfig = field(default_factory=TopDownConfig)
    min_targets: int = 3  # of the 6 target categories, at least this many in every house
    max_island_m2: float = 0.5  # free floor cut off from the main piece, at most this much
    furnish_tries: int = 8  # refurnish this often before drawing a new plan
    plan_tries: int = 20
    name: str = "small"  # the world's name (recorded in the meta of every world but small)
    outline: OutlineConfig | None = None
    # The agent's global map in this world (square, cells of SPEC.map.cell_size_m): data
    # generation and the evaluator's navigator both use it (see datagen/world/worlds.py).
    global_map_cells: int = SPEC.map.global_size_cells

    def __post_init__(self) -> None:
        if not self.name or not self.name.isidentifier():
            raise ValueError(f"name must be a short identifier, got {self.name!r}")
        if not 0 <= self.min_targets <= len(TARGET_CATEGORIES):
            raise ValueError(f"min_targets must be in 0..{len(TARGET_CATEGORIES)}, got {self.min_targets}")
        if self.max_island_m2 < 0:
            raise ValueError(f"max_island_m2 must be >= 0, got {self.max_island_m2}")
        if self.furnish_tries < 1 or self.plan_tries < 1:
            raise ValueError("furnish_tries and plan_tries must be >= 1")
        cells = self.global_map_cells
        if not (isinstance(cells, int) and not isinstance(cells, bool) and cells >= SPEC.map.local_size_cells):
            raise ValueError(f"global_map_cells must be an int >= the local map's {SPEC.map.local_size_cells}, got {cells!r}")
        map_m = cells * SPEC.map.cell_size_m
        # The least a map must do: hold the house were it centred on it. Holding it from any
        # start (the agent starts at the map's centre) takes twice the largest side:
        # `map_holds_house_from_any_start`, true of mp3d and mp3d_large, not of small,
        # which keeps the paper's 24 m (its houses are at most 16.2 m long on the test split).
        if self.plan.max_extent_m > map_m - 1.0:
            raise ValueError(f"plan.max_extent_m {self.plan.max_extent_m} m does not fit the {map_m:g} m global map "
                             f"(global_map_cells {cells}) even centred on the house, with 0.5 m a side")

    @property
    def map_holds_house_from_any_start(self) -> bool:
        """Whether the agent's global map, centred on any start, holds the whole house:
        global_map_cells x cell >= 2 x plan.max_extent_m."""
        return self.global_map_cells * SPEC.map.cell_size_m >= 2 * self.plan.max_extent_m


def house_seed(split: str, index: int) -> int:
    """The seed of house `index` of a split; a clear error outside the split's range."""
    if split not in SPLIT_SEEDS:
        raise ValueError(f"unknown split {split!r}; expected one of {list(SPLIT_SEEDS)}")
    start, stop = SPLIT_SEEDS[split]
    if not 0 <= index < stop - start:
        raise ValueError(f"house index {index} is outside split {split!r} (0..{stop - start - 1})")
    return start + index


def split_of_seed(seed: int) -> str:
    for split, (start, stop) in SPLIT_SEEDS.items():
        if start <= seed < stop:
            return split
    raise ValueError(f"seed {seed} belongs to no split {SPLIT_SEEDS}")


def _merge(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    out: list[list[float]] = []
    for lo, hi in sorted(intervals):
        if out and lo <= out[-1][1] + 1e-9:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    return [(a, b) for a, b in out]


def _subtract(pieces, holes):
    for hlo, hhi in holes:
        nxt = []
        for lo, hi in pieces:
            if hhi <= lo or hlo >= hi:
                nxt.append((lo, hi))
                continue
            if hlo > lo:
                nxt.append((lo, hlo))
            if hhi < hi:
                nxt.append((hhi, hi))
        pieces = nxt
    return pieces


def build_structure(plan: Plan, builder: MeshBuilder) -> None:
    """Floor slab, ceiling, walls with their openings cut out, lintels over doors."""
    t, H = plan.wall_thickness_m, plan.wall_height_m
    W, D = plan.width_m, plan.depth_m
    if plan.outline_rects is None:
        builder.add_box((W / 2, D / 2, -0.025), (W + t, D + t, 0.05), LABEL_FLOOR)
        builder.add_box((W / 2, D / 2, H + 0.025), (W + t, D + t, 0.05), LABEL_CEILING)
    else:  # an L, U or T outline: slab and ceiling only under its parts
        for x0, y0, x1, y1 in plan.outline_rects:
            cx, cy, sx, sy = (x0 + x1) / 2, (y0 + y1) / 2, x1 - x0 + t, y1 - y0 + t
            builder.add_box((cx, cy, -0.025), (sx, sy, 0.05), LABEL_FLOOR)
            builder.add_box((cx, cy, H + 0.025), (sx, sy, 0.05), LABEL_CEILING)
    lines: dict[tuple[str, float], list[tuple[float, float]]] = {}
    for r in plan.rooms:
        for axis, line, lo, hi in (("x", r.y0, r.x0, r.x1), ("x", r.y1, r.x0, r.x1), ("y", r.x0, r.y0, r.y1), ("y", r.x1, r.y0, r.y1)):
            lines.setdefault((axis, round(line, 6)), []).append((lo, hi))
    for (axis, line), intervals in lines.items():
        holes = [(o.lo_m, o.hi_m) for o in plan.openings if o.axis == axis and abs(o.line_m - line) < 1e-6]
        hole_edges = {round(v, 6) for h in holes for v in h}
        for lo, hi in _subtract(_merge(intervals), holes):
            # extend into the corners by half a thickness, except at the sides of an opening
            lo_e = lo if round(lo, 6) in hole_edges else lo - t / 2
            hi_e = hi if round(hi, 6) in hole_edges else hi + t / 2
            mid, length = (lo_e + hi_e) / 2, hi_e - lo_e
            if axis == "x":
                builder.add_box((mid, line, H / 2), (length, t, H), LABEL_WALL)
            else:
                builder.add_box((line, mid, H / 2), (t, length, H), LABEL_WALL)
    for o in plan.openings:
        if o.height_m < H:
            mid, length, h = (o.lo_m + o.hi_m) / 2, o.hi_m - o.lo_m, H - o.height_m
            center = (mid, o.line_m, o.height_m + h / 2) if o.axis == "x" else (o.line_m, mid, o.height_m + h / 2)
            size = (length, t, h) if o.axis == "x" else (t, length, h)
            builder.add_box(center, size, LABEL_WALL)


def _rect(x0, y0, x1, y1) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def describe(plan: Plan) -> tuple[list[Room], list[Door]]:
    t = plan.wall_thickness_m
    rooms = [Room(i, r.room_type, _rect(r.x0 + t / 2, r.y0 + t / 2, r.x1 - t / 2, r.y1 - t / 2)) for i, r in enumerate(plan.rooms)]
    doors = []
    for i, o in enumerate(plan.openings):
        mid = (o.lo_m + o.hi_m) / 2
        if o.axis == "x":
            poly, center = _rect(o.lo_m, o.line_m - t / 2, o.hi_m, o.line_m + t / 2), (mid, o.line_m)
        else:
            poly, center = _rect(o.line_m - t / 2, o.lo_m, o.line_m + t / 2, o.hi_m), (o.line_m, mid)
        doors.append(Door(i, o.kind, o.rooms, center, o.hi_m - o.lo_m, poly))
    return rooms, doors


def _keepouts(plan: Plan, clearance_m: float) -> list[tuple[float, float, float, float]]:
    out = []
    for o in plan.openings:
        lo, hi = o.lo_m - 0.1, o.hi_m + 0.1
        a, b = o.line_m - clearance_m, o.line_m + clearance_m
        out.append((lo, a, hi, b) if o.axis == "x" else (a, lo, b, hi))
    return out


def furnish(plan: Plan, rng: np.random.Generator, cfg: FurnishConfig) -> list[SceneObject]:
    keepouts = _keepouts(plan, cfg.door_clearance_m)
    t = plan.wall_thickness_m
    if cfg.recipes == "mp3d":
        rects = [(r.x0 + t / 2, r.y0 + t / 2, r.x1 - t / 2, r.y1 - t / 2) for r in plan.rooms]
        return furnish_rooms([r.room_type for r in plan.rooms], rects, keepouts, rng, cfg)
    objects: list[SceneObject] = []
    for i, r in enumerate(plan.rooms):
        rect = (r.x0 + t / 2, r.y0 + t / 2, r.x1 - t / 2, r.y1 - t / 2)
        furnish_room(RoomPlacer(i, rect, keepouts, objects, rng, cfg.attempts), r.room_type, cfg)
    return objects


def assemble(name: str, plan: Plan, objects: list[SceneObject], meta: dict) -> Scene:
    builder = MeshBuilder()
    build_structure(plan, builder)
    for obj in objects:
        build_object(builder, obj)
    mesh, labels, face_objects = builder.build()
    rooms, doors = describe(plan)
    return Scene(name, mesh, labels, face_objects, rooms, doors, objects, "procedural", meta)


def check_house(scene: Scene, topdown: TopDownMaps, cfg: HouseConfig) -> str | None:
    """Why a house is unusable, or None when it is fine."""
    present = {o.category for o in scene.objects} & set(TARGET_CATEGORIES)
    if len(present) < cfg.min_targets:
        return f"only {len(present)} target categories"
    cell_m2 = topdown.grid.cell_size_m**2
    if topdown.island_cells * cell_m2 > cfg.max_island_m2:
        return f"{topdown.island_cells * cell_m2:.2f} m2 of floor cut off"
    reached = np.unique(topdown.room_ids[topdown.traversable])
    missing = set(range(len(scene.rooms))) - set(reached.tolist())
    if missing:
        return f"rooms {sorted(missing)} not reachable"
    for target in sorted(present):  # every target in the house can be walked to
        if not is_reachable(target_sources(scene, topdown, target), topdown, cfg.topdown):
            return f"{target} not reachable"
    return None


def _world_meta(plan: Plan, cfg: HouseConfig) -> dict:
    """What a house of another world than `small` records besides (the small world's meta
    stays as it was): the world's name, the outline's kind, the room types and zones."""
    if cfg.name == "small" and plan.outline_kind is None:
        return {}
    return {
        "world": cfg.name,
        "outline": plan.outline_kind or "rect",
        "room_types": [r.room_type for r in plan.rooms],
        "room_zones": [r.zone for r in plan.rooms],
    }


def generate_house_with_topdown(seed: int, cfg: HouseConfig | None = None) -> tuple[Scene, TopDownMaps]:
    """The house of a seed and its top-down maps (computed anyway for the checks). `cfg`
    None is HouseConfig(), the small world's generator; the jobs pass their named world's
    (world_config(DEFAULT_WORLD) is mp3d, datagen/world/worlds.py)."""
    cfg = cfg or HouseConfig()
    rng = np.random.default_rng(seed)
    split = split_of_seed(seed)
    reasons = []
    for plan_try in range(cfg.plan_tries):
        plan = make_plan(rng, cfg.plan) if cfg.outline is None else make_zoned_plan(rng, cfg.plan, cfg.outline)
        for furnish_try in range(cfg.furnish_tries):
            objects = furnish(plan, rng, cfg.furnish)
            meta = {
                "generator": "distnav.procedural", "generator_version": GENERATOR_VERSION, "seed": seed,
                "split": split, "wall_height_m": plan.wall_height_m, "size_m": [plan.width_m, plan.depth_m],
                "tries": plan_try * cfg.furnish_tries + furnish_try + 1,
            }
            meta.update(_world_meta(plan, cfg))
            scene = assemble(f"{split}-{seed}", plan, objects, meta)
            topdown = compute_topdown(scene, cfg.topdown)
            why = check_house(scene, topdown, cfg)
            if why is None:
                return scene, topdown
            reasons.append(why)
    raise RuntimeError(f"seed {seed}: no valid house after {len(reasons)} tries ({reasons[-3:]})")


def generate_house(seed: int, cfg: HouseConfig | None = None) -> Scene:
    return generate_house_with_topdown(seed, cfg)[0]


def house(split: str, index: int, cfg: HouseConfig | None = None) -> Scene:
    """House `index` of a split ("train", "val", "test")."""
    return generate_house(house_seed(split, index), cfg)
