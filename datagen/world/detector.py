"""A seeded simulated object detector for the semantic sensor (DESIGN.md section 4).

It degrades the ground-truth semantic frame per object instance, like a Mask R-CNN would:
- misses that grow with distance and shrink with the object's size in the image,
- confusions between similar categories (chair/couch, couch/bed, cup/bottle/vase, ...),
- ragged mask borders (border pixels randomly dropped or grown by one pixel).
So that the "-GT" gap of the paper can be studied with the same world.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from datagen.world.categories import semantic_index

# Categories a detector plausibly mistakes for each other.
CONFUSIONS: dict[str, tuple[str, ...]] = {
    "chair": ("couch",),
    "couch": ("chair", "bed"),
    "bed": ("couch",),
    "tv": ("refrigerator",),
    "dining-table": ("bed",),
    "oven": ("refrigerator",),
    "refrigerator": ("oven",),
    "cup": ("bottle", "vase"),
    "bottle": ("cup", "vase"),
    "vase": ("bottle", "potted plant"),
    "potted plant": ("vase",),
    "book": ("clock",),
    "clock": ("book",),
    "sink": ("toilet",),
    "toilet": ("sink",),
}


@dataclass(frozen=True)
class DetectorConfig:
    miss_base: float = 0.05  # miss probability of a large, near object
    miss_per_m: float = 0.06  # added per metre of median depth
    small_object_px: float = 40.0  # instances smaller than this (pixels at 160x120) are missed more ...
    small_object_miss: float = 0.5  # ... up to this much extra
    confusion_probability: float = 0.06
    ragged_probability: float = 0.3  # per border pixel: dropped or grown

    def __post_init__(self) -> None:
        for name in ("miss_base", "small_object_miss", "confusion_probability", "ragged_probability"):
            v = getattr(self, name)
            if not 0 <= v <= 1:
                raise ValueError(f"DetectorConfig.{name} must be a probability, got {v}")
        if self.miss_per_m < 0 or self.small_object_px <= 0:
            raise ValueError("miss_per_m must be >= 0 and small_object_px > 0")


_CONFUSE = {semantic_index(k): [semantic_index(x) for x in v] for k, v in CONFUSIONS.items()}
_KERNEL = np.ones((3, 3), np.uint8)


class SimulatedDetector:
    def __init__(self, config: DetectorConfig, rng: np.random.Generator):
        self.config = config
        self.rng = rng

    def __call__(self, semantic: np.ndarray, objects: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        """Degrade a ground-truth frame. `objects` holds the object id per pixel (-1 none)."""
        cfg = self.config
        out = np.full_like(semantic, -1)
        # one instance per (object id, category): labelled pixels without an object id
        # (-1, as in scans) are told apart by their category
        key = np.where(semantic >= 0, (objects.astype(np.int64) + 1) * 64 + semantic, -1)
        for k in np.unique(key[key >= 0]):
            mask = key == k
            area = int(mask.sum())
            label = int(k % 64)
            dist = float(np.median(depth_m[mask]))
            p_miss = cfg.miss_base + cfg.miss_per_m * dist + cfg.small_object_miss * max(0.0, 1 - area / cfg.small_object_px)
            if self.rng.random() < min(p_miss, 1.0):
                continue
            if label in _CONFUSE and self.rng.random() < cfg.confusion_probability:
                label = int(self.rng.choice(_CONFUSE[label]))
            if cfg.ragged_probability > 0 and area > 4:
                m8 = mask.astype(np.uint8)
                inner = cv2.erode(m8, _KERNEL).astype(bool)
                outer = cv2.dilate(m8, _KERNEL).astype(bool)
                flip = self.rng.random(mask.shape) < cfg.ragged_probability
                mask = inner | (mask & ~flip) | (outer & ~mask & flip & (out < 0))
            out[mask] = label
        return out

