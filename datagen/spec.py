"""The numbers of DESIGN.md section 2, defined once: map, camera, agent, categories, bins.

    from datagen.spec import SPEC
    SPEC.map.cell_size_m                   # 0.05
    attrs["spec"] = SPEC.to_json()         # what a store or an export records
    check_spec(recorded, where="x.zarr")   # ValueError naming every differing field

Every layer's config dataclasses take their defaults from `SPEC`; a store or an export
records `SPEC.to_json()` and is compared with the running spec by `spec_differences`, the
one comparison (dotted paths, both values), so a number changed here can never meet data
made with the old one unnoticed. The discrete actions live here too.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from enum import IntEnum
from typing import Any

STRUCTURAL_CHANNELS: tuple[str, ...] = ("obstacle", "explored")  # map channels 0 and 1
_DERIVED = {"categories": ("map_channels",)}  # written by to_json, not constructor fields


class Action(IntEnum):
    """The four discrete actions, numbered as Habitat's ObjectNav does. STOP ends the
    episode; TURN_LEFT is counter-clockwise seen from above (the heading grows)."""

    STOP = 0
    MOVE_FORWARD = 1
    TURN_LEFT = 2
    TURN_RIGHT = 3


# Plain ints as well, for callers that keep actions in numpy arrays.
STOP, MOVE_FORWARD, TURN_LEFT, TURN_RIGHT = (int(a) for a in Action)
ACTION_NAMES: tuple[str, ...] = tuple(a.name for a in Action)


def validate_partition(partition_m: Sequence[float]) -> tuple[float, ...]:
    """Checks and returns a distance partition (upper bin edges, the last inf) as floats."""
    edges = tuple(float(e) for e in partition_m)
    if not 2 <= len(edges) <= 255:  # bin indices are stored as uint8
        raise ValueError(f"a partition needs 2 to 255 bins, got {len(edges)}: {list(partition_m)}")
    if not math.isinf(edges[-1]) or edges[-1] < 0:
        raise ValueError(f"a partition must end with inf, got {list(partition_m)}")
    finite = edges[:-1]
    if any(not math.isfinite(e) or e <= 0 for e in finite):
        raise ValueError(f"partition edges must be finite and > 0 before the last, got {list(partition_m)}")
    if any(b <= a for a, b in zip(finite, finite[1:])):
        raise ValueError(f"partition edges must increase strictly, got {list(partition_m)}")
    return edges


def _positive(obj, *names: str) -> None:
    for name in names:
        v = getattr(obj, name)
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and 0 < v < math.inf):
            raise ValueError(f"{type(obj).__name__}.{name} must be a finite number > 0, got {v!r}")


@dataclass(frozen=True)
class MapSpec:
    """The agent's map: 5 cm cells, a 24 m global map, the 12 m local window, B_exp."""

    cell_size_m: float = 0.05
    global_size_cells: int = 480
    local_size_cells: int = 240
    recenter_every_steps: int = 25
    frontier_radius_m: float = 1.0  # B_exp: cells within this of the frontier
    obstacle_min_height_m: float = 0.25  # the obstacle / semantic band starts here ...
    obstacle_above_camera_m: float = 0.01  # ... and ends this far above the camera

    def __post_init__(self) -> None:
        _positive(self, "cell_size_m", "global_size_cells", "local_size_cells", "recenter_every_steps", "frontier_radius_m")
        for name in ("global_size_cells", "local_size_cells", "recenter_every_steps"):
            if not isinstance(getattr(self, name), int):
                raise ValueError(f"MapSpec.{name} must be an int, got {getattr(self, name)!r}")
        if self.local_size_cells > self.global_size_cells:
            raise ValueError(f"local_size_cells {self.local_size_cells} exceeds global_size_cells {self.global_size_cells}")
        if not 0 <= self.obstacle_min_height_m < math.inf or not 0 <= self.obstacle_above_camera_m < math.inf:
            raise ValueError("obstacle_min_height_m and obstacle_above_camera_m must be finite and >= 0")


@dataclass(frozen=True)
class CameraSpec:
    """The RGB-D camera: 0.88 m high, level, HFOV 79 deg, 640 x 480, mapped at stride 4."""

    height_m: float = 0.88
    hfov_deg: float = 79.0
    width_px: int = 640
    height_px: int = 480
    map_stride: int = 4  # mapping at 160 x 120
    min_depth_m: float = 0.5
    max_depth_m: float = 5.0

    def __post_init__(self) -> None:
        if not 0 < self.hfov_deg < 180:
            raise ValueError(f"hfov_deg must be in (0, 180), got {self.hfov_deg}")
        if self.width_px < 1 or self.height_px < 1:
            raise ValueError(f"image size must be positive, got {self.width_px} x {self.height_px}")
        if self.map_stride < 1 or self.width_px % self.map_stride or self.height_px % self.map_stride:
            raise ValueError(f"map_stride {self.map_stride} must divide {self.width_px} x {self.height_px}")
        if not 0 <= self.min_depth_m < self.max_depth_m:
            raise ValueError(f"need 0 <= min_depth_m < max_depth_m, got {self.min_depth_m}, {self.max_depth_m}")
        if self.height_m <= 0:
            raise ValueError(f"height_m must be > 0, got {self.height_m}")


@dataclass(frozen=True)
class AgentSpec:
    """The agent's body, its action magnitudes and the episode's rules."""

    radius_m: float = 0.18
    height_m: float = 0.88
    forward_step_m: float = 0.25  # MOVE_FORWARD
    turn_deg: float = 30.0  # TURN_LEFT / TURN_RIGHT
    max_steps: int = 500  # per episode
    success_distance_m: float = 1.0  # STOP within this geodesic distance of a goal object

    def __post_init__(self) -> None:
        _positive(self, "radius_m", "height_m", "forward_step_m", "turn_deg", "max_steps", "success_distance_m")
        if not isinstance(self.max_steps, int):
            raise ValueError(f"AgentSpec.max_steps must be an int, got {self.max_steps!r}")
        if self.turn_deg >= 360:
            raise ValueError(f"AgentSpec.turn_deg must be below 360, got {self.turn_deg}")


@dataclass(frozen=True)
class CategorySpec:
    """The 15 semantic categories (map channels 2..16, in this order) and the targets,
    which are the first n_T of them (the target of index t is map channel 2 + t)."""

    semantic: tuple[str, ...] = (
        "chair", "couch", "potted plant", "bed", "toilet", "tv",
        "dining-table", "oven", "sink", "refrigerator",
        "book", "clock", "vase", "cup", "bottle",
    )
    targets: tuple[str, ...] = ("chair", "couch", "potted plant", "bed", "toilet", "tv")

    def __post_init__(self) -> None:
        for name in ("semantic", "targets"):
            v = getattr(self, name)
            if isinstance(v, str) or not all(isinstance(c, str) and c for c in v):
                raise ValueError(f"CategorySpec.{name} must be a sequence of names, got {v!r}")
            object.__setattr__(self, name, tuple(v))
            if len(set(v)) != len(v):
                raise ValueError(f"CategorySpec.{name} has a repeated name: {list(v)}")
        if not self.semantic or set(self.semantic) & set(STRUCTURAL_CHANNELS):
            raise ValueError(f"CategorySpec.semantic must be non-empty and avoid {STRUCTURAL_CHANNELS}")
        unknown = [t for t in self.targets if t not in self.semantic]
        if not self.targets or unknown:
            raise ValueError(f"targets {unknown or '(none)'} are not among the semantic categories {list(self.semantic)}")
        if self.targets != self.semantic[: len(self.targets)]:
            raise ValueError(f"the targets {list(self.targets)} must be the first {len(self.targets)} semantic categories")

    @property
    def map_channels(self) -> tuple[str, ...]:
        return (*STRUCTURAL_CHANNELS, *self.semantic)


@dataclass(frozen=True)
class Spec:
    map: MapSpec = field(default_factory=MapSpec)
    camera: CameraSpec = field(default_factory=CameraSpec)
    agent: AgentSpec = field(default_factory=AgentSpec)
    categories: CategorySpec = field(default_factory=CategorySpec)
    # distance bins: upper edges of [0,1), [1,2), [2,4), [4,8), [8,inf]
    default_partition_m: tuple[float, ...] = (1.0, 2.0, 4.0, 8.0, math.inf)

    def __post_init__(self) -> None:
        object.__setattr__(self, "default_partition_m", validate_partition(self.default_partition_m))
        if self.map.obstacle_min_height_m >= self.obstacle_max_height_m:
            raise ValueError(f"the obstacle band {self.map.obstacle_min_height_m}..{self.obstacle_max_height_m} m is empty")
        if self.camera.height_m > self.agent.height_m:
            raise ValueError(f"the camera ({self.camera.height_m} m) sits above the agent's height {self.agent.height_m} m")

    @property
    def obstacle_max_height_m(self) -> float:
        """Top of the obstacle / semantic band: camera height + obstacle_above_camera_m."""
        return self.camera.height_m + self.map.obstacle_above_camera_m

    def to_json(self) -> dict:
        """A JSON-ready dict: tuples as lists, inf as "inf", plus map_channels (derived)."""
        d = _jsonable(asdict(self))
        d["categories"]["map_channels"] = list(self.categories.map_channels)
        return d

    @classmethod
    def from_json(cls, d: Mapping) -> Spec:
        """The inverse of to_json; unknown or inconsistent fields raise ValueError."""
        try:
            parts = {k: dict(d[k]) for k in ("map", "camera", "agent", "categories")}
            for section, names in _DERIVED.items():
                for name in names:
                    parts[section].pop(name, None)
            extra = set(d) - {"map", "camera", "agent", "categories", "default_partition_m"}
            if extra:
                raise ValueError(f"unknown spec fields {sorted(extra)}")
            spec = cls(
                map=MapSpec(**parts["map"]), camera=CameraSpec(**parts["camera"]), agent=AgentSpec(**parts["agent"]),
                categories=CategorySpec(**{k: tuple(v) for k, v in parts["categories"].items()}),
                default_partition_m=tuple(float(e) for e in d["default_partition_m"]),
            )
        except (KeyError, TypeError) as e:
            raise ValueError(f"not a spec: {type(e).__name__}: {e}") from e
        diffs = spec_differences(d, spec)
        if diffs:
            raise ValueError(f"inconsistent spec: {'; '.join(diffs)}")
        return spec


SPEC = Spec()  # the running spec: every default in distnav comes from here


def _jsonable(v: Any) -> Any:
    if isinstance(v, Mapping):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return v


def _flatten(d: Mapping, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        path = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, path + "."))
        else:
            out[path] = v
    return out


def spec_differences(recorded: Mapping, running: Spec = SPEC) -> list[str]:
    """Every field where a recorded spec (a to_json dict) and the running one differ, by
    dotted path with both values; fields missing from either side are differences too.
    Empty when they are equal."""
    rec = _flatten(_jsonable(recorded))
    run = _flatten(running.to_json())
    out = []
    for path in sorted(set(rec) | set(run)):
        if path not in rec:
            out.append(f"{path}: not recorded (running {run[path]!r})")
        elif path not in run:
            out.append(f"{path}: recorded {rec[path]!r}, not in the running spec")
        elif rec[path] != run[path]:
            out.append(f"{path}: recorded {rec[path]!r}, running {run[path]!r}")
    return out


def spec_from_fields(fields: Mapping[str, Any], running: Spec = SPEC, whole: Sequence[str] = ()) -> dict:
    """The running spec's to_json with some fields replaced by recorded values, given by
    dotted path: the comparable form of a store's or export's older, separate attributes.
    The sections named in `whole` (e.g. "camera") are recorded whole: they start empty
    rather than from the running values, so a field the record lacks is a difference."""
    d = running.to_json()
    for section in whole:
        d[section] = {}
    for path, value in fields.items():
        *parents, name = path.split(".")
        node = d
        for p in parents:
            node = node.setdefault(p, {})
        node[name] = _jsonable(value)
    return d


def check_spec(recorded: Mapping | None, where: str, running: Spec = SPEC, fields: Mapping[str, Any] | None = None,
               whole: Sequence[str] = ()) -> None:
    """Raise a ValueError naming `where` and every difference between a recorded spec and
    the running one. `fields` (dotted path -> value): separately recorded values, checked
    the same way (see spec_from_fields, and its `whole`); both are checked when both are
    given; `recorded` None: data made before the spec was recorded, checked on its
    `fields` alone."""
    diffs = [] if recorded is None else spec_differences(recorded, running)
    if fields or whole:
        own = spec_differences(spec_from_fields(fields or {}, running, whole), running)
        diffs += [x for x in own if x not in diffs]
    if diffs:
        raise ValueError(
            f"{where} was made with another spec than this distnav's (datagen/spec.py), "
            f"{len(diffs)} difference{'s' if len(diffs) > 1 else ''}: " + "; ".join(diffs)
        )

