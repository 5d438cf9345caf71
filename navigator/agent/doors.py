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

import numpy as np

from datagen.world.camera import Pose


class DoorClassifier(Protocol):
    def __call__(self, rgb: np.ndarray | None, depth_m: np.ndarray, pose: Pose) -> float: ...
