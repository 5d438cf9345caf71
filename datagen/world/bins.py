"""Distance bins: pure functions of the continuous ground-truth distance (metres).

A partition lists the upper edges of the bins, the last one infinite: the default
(1, 2, 4, 8, inf), datagen.spec's, gives [0,1), [1,2), [2,4), [4,8), [8,inf]. Class weights
run linearly from 5 (nearest bin) to 1 (farthest), as in DESIGN.md section 2.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from datagen.spec import SPEC, validate_partition

DEFAULT_PARTITION_M: tuple[float, ...] = SPEC.default_partition_m
# The five partitions of the paper's table III.
PAPER_PARTITIONS_M: tuple[tuple[float, ...], ...] = (
    DEFAULT_PARTITION_M,
    (1.0, 2.0, 4.0, math.inf),
    (1.0, 2.0, math.inf),
    (1.0, math.inf),
    (2.0, 4.0, 8.0, 12.0, math.inf),
)


def distance_to_bins(distance_m: np.ndarray, partition_m: Sequence[float] = DEFAULT_PARTITION_M) -> np.ndarray:
    """uint8 bin index of every distance; +inf (unreachable) falls in the last bin.

    NaN is rejected: ground truth never contains it, so one means a bug upstream.
    """
    edges = validate_partition(partition_m)
    d = np.asarray(distance_m)
    if np.isnan(d).any():
        raise ValueError("distance_to_bins: the distance map contains NaN")
    if (d < 0).any():
        raise ValueError(f"distance_to_bins: negative distance {float(d.min())}")
    return np.searchsorted(np.asarray(edges[:-1]), d, side="right").astype(np.uint8)


def class_weights(n_bins: int) -> np.ndarray:
    """Cross-entropy weight per bin: 5 for the nearest down to 1 for the farthest."""
    if n_bins < 2:
        raise ValueError(f"class_weights needs at least 2 bins, got {n_bins}")
    return np.linspace(5.0, 1.0, n_bins)


def bin_midpoints_m(partition_m: Sequence[float] = DEFAULT_PARTITION_M, last_bin_m: float | None = None) -> np.ndarray:
    """A representative distance per bin: the midpoint, and for the open last bin
    `last_bin_m` (default: twice its lower edge)."""
    edges = validate_partition(partition_m)
    lower = (0.0, *edges[:-1])
    mids = [(lo + hi) / 2 for lo, hi in zip(lower[:-1], edges[:-1])]
    mids.append(last_bin_m if last_bin_m is not None else 2.0 * lower[-1])
    return np.asarray(mids)
