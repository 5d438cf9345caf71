"""A square window cut out of a raster stack, padded where it leaves the raster."""

from __future__ import annotations

import numpy as np


def crop_window(a: np.ndarray, origin_rc, size: int, fill=0, dtype=None) -> np.ndarray:
    """a[..., r0:r0+size, c0:c0+size] for origin_rc = (r0, c0), which may lie partly or
    wholly outside `a`: the cells outside it are `fill`. The result is a new array of
    `dtype` (default a's)."""
    r0, c0 = int(origin_rc[0]), int(origin_rc[1])
    out = np.full((*a.shape[:-2], size, size), fill, dtype=a.dtype if dtype is None else dtype)
    h, w = a.shape[-2:]
    rs, re, cs, ce = max(r0, 0), min(r0 + size, h), max(c0, 0), min(c0 + size, w)
    if rs < re and cs < ce:
        out[..., rs - r0: re - r0, cs - c0: ce - c0] = a[..., rs:re, cs:ce]
    return out
