"""What the navigator reads from a robot each step, checked: `parse_observation`.

An observation is any object with the attributes `depth_m`, `semantic`, `rgb` and `pose`,
or a Mapping with those keys (`rgb` may be left out):
- `depth_m` (H, W) float, metres; 0 marks a pixel with no return (nothing inside the
  camera's range: what the simulator gives for a wall closer than `min_depth_m` and for
  open space beyond `max_depth_m`);
- `semantic` (H, W) integer labels (-1 = none, 0..14 the categories) or (15, H, W) bool masks;
- `rgb` (H, W, 3) uint8, or None;
- `pose` (x_m, y_m, heading_deg) as a Pose, a Mapping with those keys, or any 3-sequence.
(H, W) is the camera's mapping resolution (160 x 120 by default).

The depth is checked for what a wrong unit or a broken sensor stream gives (the thresholds
are an ObservationConfig, NavigatorConfig.observation):
- no value may be negative;
- at least `min_finite_fraction` (default half) of the pixels must be finite: NaN and
  +-inf are taken as "no return" (set to 0 in the returned depth) on the rest, but a frame
  mostly NaN or inf is a sensor fault, not a view of open space (which is 0, see above);
- the returns (finite and > 0) must be plausible metres: a median above `median_limit_m`
  (20 m, four times the camera's 5 m range) or any value above `depth_limit_m` (100 m) is
  refused with the hint that the frame looks like millimetres.
Labels are range-checked on their own dtype before the cast to int16 (an int32 65536 must
not wrap to category 0). Every error is a ValueError naming the field and what was given.
`check_pose_in_map` refuses a pose outside the mapper's global map (by default a 24 m
square centred on the start, +-12 m), before the navigator updates anything.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from datagen.world.camera import Pose
from datagen.world.categories import NUM_SEMANTIC

FIELDS = ("depth_m", "semantic", "rgb", "pose")
_MISSING = object()


@dataclass(frozen=True)
class ObservationConfig:
    """The plausibility checks of a depth frame (module docstring). A real sensor leaves
    NaN at edges and on glass on a few per cent of the frame; the simulator never does."""

    min_finite_fraction: float = 0.5
    # A frame of valid returns at the camera's 5 m limit has a median of 5 m; a room seen in
    # millimetres has a median of ~2000. 20 m keeps a factor of 4 from either.
    median_limit_m: float = 20.0
    depth_limit_m: float = 100.0  # no indoor return is this far; in millimetres, any return from 0.1 m is

    def __post_init__(self) -> None:
        f = self.min_finite_fraction
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not 0 < f <= 1:
            raise ValueError(f"ObservationConfig.min_finite_fraction must be in (0, 1], got {f!r}")
        for name in ("median_limit_m", "depth_limit_m"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < math.inf:
                raise ValueError(f"ObservationConfig.{name} must be a finite number > 0, got {v!r}")
        if self.median_limit_m > self.depth_limit_m:
            raise ValueError(
                f"ObservationConfig.median_limit_m {self.median_limit_m} exceeds depth_limit_m {self.depth_limit_m}"
            )


def _describe(v) -> str:
    """What was received, for a message: shape and dtype of an array, else type and repr."""
    if isinstance(v, np.ndarray):
        return f"an array of shape {v.shape}, dtype {v.dtype}"
    r = repr(v)
    return f"{type(v).__name__} {r[:80] + '...' if len(r) > 80 else r}"


def _field(obs, name: str):
    if isinstance(obs, Mapping):
        return obs.get(name, _MISSING)
    return getattr(obs, name, _MISSING)


def parse_observation(obs, camera, config: ObservationConfig | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, Pose]:
    """(depth, labels, rgb, pose) of an observation, checked against the camera (module
    docstring); `depth` has its NaN / inf pixels set to 0, `labels` is (H, W) int16."""
    cfg = config or ObservationConfig()
    if not isinstance(obs, Mapping) and not hasattr(obs, "depth_m"):
        raise ValueError(
            f"an observation is an object with the attributes {', '.join(FIELDS)} or a Mapping with those keys; "
            f"got {_describe(obs)}, which has no depth_m"
        )
    h, w = camera.height_px // camera.map_stride, camera.width_px // camera.map_stride
    depth = _check_depth(_field(obs, "depth_m"), h, w, camera, cfg)
    labels = _check_labels(_field(obs, "semantic"), h, w)
    rgb = _field(obs, "rgb")
    rgb = None if rgb is _MISSING else rgb
    if rgb is not None and (not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3):
        raise ValueError(f"observation rgb must be an (H, W, 3) array or None, got {_describe(rgb)}")
    return depth, labels, rgb, _check_pose(_field(obs, "pose"))


def _check_depth(depth, h: int, w: int, camera, cfg: ObservationConfig) -> np.ndarray:
    if not isinstance(depth, np.ndarray) or depth.shape != (h, w) or depth.dtype.kind != "f":
        got = "nothing" if depth is _MISSING else _describe(depth)
        raise ValueError(f"observation depth_m must be a float ({h}, {w}) array in metres, got {got}")
    finite = np.isfinite(depth)
    negative = depth < 0  # -inf included; NaN compares False
    if negative.any():
        n = int(negative.sum())
        raise ValueError(
            f"observation depth_m has {n} negative value{'s' if n > 1 else ''} of {depth.size} (min {float(depth[negative].min()):.4g}): "
            "depth is a distance in metres, >= 0, with 0 for no return"
        )
    share = float(finite.mean())
    if share < cfg.min_finite_fraction:
        nan = int(np.isnan(depth).sum())
        raise ValueError(
            f"observation depth_m is finite on only {share:.1%} of its {h} x {w} pixels ({nan} NaN, "
            f"{depth.size - nan - int(finite.sum())} inf); at least {cfg.min_finite_fraction:.0%} must be "
            "(ObservationConfig.min_finite_fraction): give 0 for a pixel with no return"
        )
    returns = depth[finite & (depth > 0)]
    if returns.size:
        median, top = float(np.median(returns)), float(returns.max())
        if median > cfg.median_limit_m or top > cfg.depth_limit_m:
            raise ValueError(
                f"observation depth_m looks like millimetres: its returns have a median of {median:.4g} m and a maximum "
                f"of {top:.4g} m, for a camera of range {camera.min_depth_m}..{camera.max_depth_m} m (accepted: a median "
                f"up to {cfg.median_limit_m} m, values up to {cfg.depth_limit_m} m, ObservationConfig): "
                "depth_m is metres, divide millimetres by 1000"
            )
    return depth if share == 1.0 else np.where(finite, depth, 0).astype(depth.dtype)


def _check_labels(sem, h: int, w: int) -> np.ndarray:
    if not isinstance(sem, np.ndarray):
        got = "nothing" if sem is _MISSING else _describe(sem)
        raise ValueError(f"observation semantic must be an array, got {got}")
    if sem.shape == (NUM_SEMANTIC, h, w) and sem.dtype == bool:
        return np.where(sem.any(axis=0), sem.argmax(axis=0), -1).astype(np.int16)
    if sem.shape == (h, w) and sem.dtype.kind in "iu":
        if sem.size:  # the range on the labels' own dtype: a cast first could wrap 65536 to 0
            lo, hi = int(sem.min()), int(sem.max())
            if lo < -1 or hi >= NUM_SEMANTIC:
                raise ValueError(
                    f"observation semantic labels must be in -1..{NUM_SEMANTIC - 1}, got {lo}..{hi} ({sem.dtype})"
                )
        return sem.astype(np.int16)
    raise ValueError(
        f"observation semantic must be ({h}, {w}) integer labels or ({NUM_SEMANTIC}, {h}, {w}) bool masks, "
        f"got {_describe(sem)}"
    )


def _check_pose(p) -> Pose:
    if not isinstance(p, Pose):
        values = tuple(p.get(k) for k in ("x_m", "y_m", "heading_deg")) if isinstance(p, Mapping) else p
        try:
            if isinstance(p, (str, bytes)):
                raise TypeError("a string")
            x, y, hd = (float(v) for v in values)
        except (TypeError, ValueError) as e:
            raise ValueError(
                f"observation pose must be a Pose, (x_m, y_m, heading_deg) or a Mapping with those keys, "
                f"got {'nothing' if p is _MISSING else _describe(p)}"
            ) from e
        p = Pose(x, y, hd)
    if not all(math.isfinite(v) for v in (p.x_m, p.y_m, p.heading_deg)):
        raise ValueError(f"observation pose is not finite: {p}")
    return p


def check_pose_in_map(pose: Pose, mapper) -> None:
    """ValueError when `pose` lies outside the global map of `mapper` (a SemanticMapper
    reset at the episode's start): the map's extent is fixed at the start (centred there),
    and a pose beyond it can be neither mapped nor planned from."""
    if mapper.in_global_map(pose):
        return
    x0, x1, y0, y1 = mapper.global_extent_m
    cfg = mapper.config
    raise ValueError(
        f"observation pose ({pose.x_m:.2f}, {pose.y_m:.2f}) m lies outside the navigator's global map, "
        f"x {x0:.2f}..{x1:.2f} m and y {y0:.2f}..{y1:.2f} m ({cfg.global_size_cells} x {cfg.global_size_cells} cells "
        f"of {cfg.cell_size_m} m centred on the episode's first pose): a pose in another frame or unit, or a "
        "larger area than the map holds (raise NavigatorConfig.mapper.global_size_cells)"
    )
