"""What the navigator reads from a robot each step, checked: `parse_observation`.

An observation is any object with `depth_m` (H, W) float metres (0 = no return),
`semantic` (H, W) integer labels (-1 = none, 0..14 the categories) or (15, H, W) bool
masks, `rgb` (H, W, 3) uint8 or None, and `pose` (x_m, y_m, heading_deg) as a Pose or any
3-sequence; (H, W) is the camera's mapping resolution (160 x 120 by default). A wrong shape,
dtype, label or pose raises a ValueError that names the field and what was given.
"""

from __future__ import annotations

import math

import numpy as np

from datagen.world.camera import Pose
from datagen.world.categories import NUM_SEMANTIC


def parse_observation(obs, camera) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, Pose]:
    """(depth, labels, rgb, pose) of an observation, checked against the camera."""
    h, w = camera.height_px // camera.map_stride, camera.width_px // camera.map_stride
    depth = getattr(obs, "depth_m", None)
    if not isinstance(depth, np.ndarray) or depth.shape != (h, w) or depth.dtype.kind != "f":
        got = None if not isinstance(depth, np.ndarray) else f"{depth.shape} {depth.dtype}"
        raise ValueError(f"observation depth_m must be a float ({h}, {w}) array in metres, got {got}")
    sem = getattr(obs, "semantic", None)
    if not isinstance(sem, np.ndarray):
        raise ValueError(f"observation semantic must be an array, got {type(sem).__name__}")
    if sem.shape == (NUM_SEMANTIC, h, w) and sem.dtype == bool:
        labels = np.where(sem.any(axis=0), sem.argmax(axis=0), -1).astype(np.int16)
    elif sem.shape == (h, w) and sem.dtype.kind in "iu":
        labels = sem.astype(np.int16)
        if labels.size and (labels.min() < -1 or labels.max() >= NUM_SEMANTIC):
            raise ValueError(f"observation semantic labels must be in -1..{NUM_SEMANTIC - 1}, got {labels.min()}..{labels.max()}")
    else:
        raise ValueError(
            f"observation semantic must be ({h}, {w}) integer labels or ({NUM_SEMANTIC}, {h}, {w}) bool masks, got {sem.shape} {sem.dtype}"
        )
    rgb = getattr(obs, "rgb", None)
    if rgb is not None and (not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3):
        raise ValueError(f"observation rgb must be (H, W, 3) or None, got {getattr(rgb, 'shape', type(rgb).__name__)}")
    p = getattr(obs, "pose", None)
    if not isinstance(p, Pose):
        try:
            x, y, hd = (float(v) for v in p)
        except (TypeError, ValueError) as e:
            raise ValueError(f"observation pose must be a Pose or (x_m, y_m, heading_deg), got {p!r}") from e
        p = Pose(x, y, hd)
    if not all(math.isfinite(v) for v in (p.x_m, p.y_m, p.heading_deg)):
        raise ValueError(f"observation pose is not finite: {p}")
    return depth, labels, rgb, p
