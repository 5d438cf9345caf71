"""The agent's camera and pose: the pinhole model shared by the renderer and the mapper.

Camera per DESIGN.md section 2: 0.88 m above the floor, HFOV 79 deg, 640 x 480, looking
level. Mapping uses a stride-4 subsample (160 x 120): subsample pixel (i, j) is full-
resolution pixel (4i + 2, 4j + 2), as SemExp's `depth[ds // 2::ds, ds // 2::ds]`, and is
rendered directly at that pixel's centre. Image coordinates: u to the right, v down, pixel
(j, i) centred at (j + 0.5, i + 0.5); the principal point is the image centre.

Pose: world x, y (metres) and heading (degrees, counter-clockwise from +x, seen from above).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from datagen.spec import CameraSpec


@dataclass(frozen=True)
class Pose:
    x_m: float
    y_m: float
    heading_deg: float

    @property
    def heading_rad(self) -> float:
        return math.radians(self.heading_deg)

    @property
    def forward_xy(self) -> np.ndarray:
        return np.array([math.cos(self.heading_rad), math.sin(self.heading_rad)])


@dataclass(frozen=True)
class CameraConfig(CameraSpec):
    """The camera of datagen.spec (its numbers and validation) with the pinhole model."""

    @property
    def focal_px(self) -> float:
        """Focal length in full-resolution pixels (square pixels)."""
        return (self.width_px / 2) / math.tan(math.radians(self.hfov_deg) / 2)

    def pixel_centers(self, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """(u, v) full-resolution image coordinates of the pixels rendered at `stride`:
        arrays of shape (height_px // stride, width_px // stride)."""
        if self.width_px % stride or self.height_px % stride:
            raise ValueError(f"stride {stride} must divide {self.width_px} x {self.height_px}")
        off = stride // 2 + 0.5 if stride > 1 else 0.5
        u = np.arange(self.width_px // stride) * stride + off
        v = np.arange(self.height_px // stride) * stride + off
        return np.meshgrid(u, v)

    def camera_rays(self, stride: int = 1) -> np.ndarray:
        """(H, W, 3) ray directions in the camera frame (x right, y down, z forward), z = 1,
        so that planar depth equals the ray parameter. Cached and read-only."""
        return _camera_rays(self, stride)


@lru_cache(maxsize=16)
def _camera_rays(camera: CameraConfig, stride: int) -> np.ndarray:
    u, v = camera.pixel_centers(stride)
    f = camera.focal_px
    rays = np.stack([(u - camera.width_px / 2) / f, (v - camera.height_px / 2) / f, np.ones_like(u)], -1)
    rays.setflags(write=False)
    return rays


def camera_to_world(pose: Pose, camera: CameraConfig) -> tuple[np.ndarray, np.ndarray]:
    """(R, t): world = R @ camera + t for camera coordinates (x right, y down, z forward)."""
    fwd = np.array([math.cos(pose.heading_rad), math.sin(pose.heading_rad), 0.0])
    right = np.array([math.sin(pose.heading_rad), -math.cos(pose.heading_rad), 0.0])
    down = np.array([0.0, 0.0, -1.0])
    R = np.stack([right, down, fwd], axis=1)
    return R, np.array([pose.x_m, pose.y_m, camera.height_m])


def depth_to_points(depth_m: np.ndarray, pose: Pose, camera: CameraConfig, stride: int) -> np.ndarray:
    """(H, W, 3) world points of a planar depth image rendered at `stride` (no validity
    check: callers mask depth outside [min_depth_m, max_depth_m])."""
    rays = camera.camera_rays(stride)
    R, t = camera_to_world(pose, camera)
    return (rays * depth_m[..., None]) @ R.T + t
