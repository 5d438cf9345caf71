"""The door classifier of the door-exploring-first strategy (DEF): the probability that the
current frame shows a door or open passage.

The paper trains a classifier on the RGB frame. Until distnav has a learned one, the
world's door masks serve as an oracle (`OracleDoorClassifier`), and every DEF row that uses
it says so. Anything with the `DoorClassifier` signature plugs in:

    def my_classifier(rgb, depth_m, pose) -> float: ...   # probability in [0, 1]
    Navigator.from_export(export, strategy="def", door_classifier=my_classifier)
"""

from __future__ import annotations

from typing import Protocol

import cv2
import numpy as np

from datagen.camera import CameraConfig, Pose, depth_to_points
from datagen.topdown import TopDownMaps


class DoorClassifier(Protocol):
    def __call__(self, rgb: np.ndarray | None, depth_m: np.ndarray, pose: Pose) -> float: ...


class OracleDoorClassifier:
    """1.0 when valid depth pixels of the frame land on a door opening of the world (its
    floor polygon grown by `margin_cells`), else 0.0: the door is in view and not hidden
    behind a wall, within the depth range.

    `min_pixels` guards against a few grazing rays through a wall's edge."""

    name = "oracle door masks"

    def __init__(self, topdown: TopDownMaps, camera: CameraConfig | None = None, margin_cells: int = 2, min_pixels: int = 4):
        if margin_cells < 0 or min_pixels < 1:
            raise ValueError(f"need margin_cells >= 0 and min_pixels >= 1, got {margin_cells}, {min_pixels}")
        self.grid = topdown.grid
        self.camera = camera or CameraConfig()
        doors = (topdown.door_ids >= 0).astype(np.uint8)
        if margin_cells:
            k = 2 * margin_cells + 1
            doors = cv2.dilate(doors, np.ones((k, k), np.uint8))
        self.doors = doors.astype(bool)
        self.min_pixels = min_pixels

    def __call__(self, rgb: np.ndarray | None, depth_m: np.ndarray, pose: Pose) -> float:
        cam = self.camera
        stride = cam.width_px // depth_m.shape[1]
        valid = (depth_m >= cam.min_depth_m) & (depth_m <= cam.max_depth_m)
        if not valid.any():
            return 0.0
        pts = depth_to_points(depth_m, pose, cam, stride)[valid]
        r, c = self.grid.cell_index(pts[:, :2])
        h, w = self.doors.shape
        ok = (r >= 0) & (r < h) & (c >= 0) & (c < w)
        hits = int(self.doors[r[ok], c[ok]].sum())
        return 1.0 if hits >= self.min_pixels else 0.0
