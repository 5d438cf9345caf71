"""The rooms of a private block: a corridor along its axis with a row of rooms on each side.

    for layout in corridor_layouts(block, units, end_room, cfg, rng): ...   # see datagen/world/zoning.py

A block's units (bedroom suites, shared bathrooms, linen closets; datagen/world/
programme.py) become slots along the rows, one room each or two stacked across a row (a
suite's bathroom on the corridor side and its closet behind it, entered from the
bedroom). A suite stays on one side of the corridor when the rows' depths allow it; the
rows share the block's depth by area; each slice is at least its room's minimum side and
wide enough for its aspect. A master bedroom may close the block's far end across the
corridor and the second row (the corridor then ends at its door), its closet and bathroom
closing the first row beside it. A wing may have a single row, its corridor along one
side. Layouts are yielded in the block's local frame (u along the axis from its open end,
v across) and placed with `to_block_frame`.
"""

from __future__ import annotations

import math

import numpy as np

from datagen.world.outline import Block, OutlineConfig
from datagen.world.programme import ProgRoom

# Shortest side per room type (m): a door needs 1.22 m of wall (0.8 m, the wall thickness
# and 0.15 m each side), a dining table with chairs and walkways around it 3.4 m.
MIN_SIDE_M = {"bathroom": 1.7, "toilet": 1.3, "closet": 1.3, "corridor": 1.3, "laundry": 1.6, "utility_room": 1.4,
              "entryway": 1.6, "dining_room": 3.4, "living_room": 3.4, "family_room": 3.2, "bedroom": 2.6,
              "garage": 3.2}
DEFAULT_MIN_SIDE_M = 2.4
DEFAULT_MAX_ASPECT = 2.8
STACKED_FAR_MIN_M = 1.45  # the room behind another in a row: its door on a neighbour's side
MAX_ASPECT = {"corridor": math.inf, "closet": 3.5, "entryway": 3.2, "laundry": 3.2, "utility_room": 3.2, "toilet": 3.0, "garage": 2.5}


def _slots(units: list[list[ProgRoom]], end_room: bool, cfg: OutlineConfig, rng: np.random.Generator):
    """The slots of a corridor block (each one room, or two stacked across the row) per
    unit, the room across its far end (or None) and the slots that must close the first
    row beside it (that room's closet and bathroom)."""
    units = [list(u) for u in units]
    end, tail = None, []
    if end_room:
        bedrooms = [(r.area_m2, i, j) for i, u in enumerate(units) for j, r in enumerate(u) if r.room_type == "bedroom"]
        if bedrooms:
            _a, i, j = max(bedrooms)
            end = units[i].pop(j)
            tail = [[m] for m in units.pop(i)]
    groups: list[list[list[ProgRoom]]] = []
    for u in units:
        mates = [r for r in u if r.room_type != "bedroom"]
        if len(u) == 3 and len(mates) == 2 and rng.random() < cfg.stack_probability:
            bed = next(r for r in u if r.room_type == "bedroom")
            stacked = sorted(mates, key=lambda r: r.room_type != "bathroom")  # the bathroom on the corridor side
            groups.append([[bed], stacked] if rng.random() < 0.5 else [stacked, [bed]])
        else:
            groups.append([[r] for r in u])
    return groups, end, tail


def min_side(room_type: str) -> float:
    return MIN_SIDE_M.get(room_type, DEFAULT_MIN_SIDE_M)


def max_aspect(room_type: str) -> float:
    return MAX_ASPECT.get(room_type, DEFAULT_MAX_ASPECT)


def _widths(areas: list[float], minimum: list[float], depth: float, length: float) -> list[float] | None:
    """Slice widths along a row of the given depth: proportional to the areas, at least the
    minimum each, the others shrunk to keep the row's length; None if that cannot be."""
    w = np.asarray(areas, dtype=float) / depth
    w *= length / w.sum()
    mins = np.asarray(minimum, dtype=float)
    fixed = np.zeros(len(w), dtype=bool)
    while True:
        small = ~fixed & (w < mins - 1e-9)
        if not small.any():
            return w.tolist()
        fixed |= small
        w[small] = mins[small]
        free, rest = length - w[fixed].sum(), ~fixed
        if not rest.any() or free <= 0:
            return None
        w[rest] *= free / w[rest].sum()


def _row_depth_ok(slots: list[list[ProgRoom]], depth: float) -> bool:
    """A row of this depth can hold its slots: a room alone at least its minimum side, two
    stacked rooms both at their minimum sides at their share of the depth."""
    for s in slots:
        if len(s) == 1:
            if depth < min_side(s[0].room_type) - 1e-9:
                return False
        else:  # the room behind is entered from a neighbour's side: deep enough for a door
            d0 = depth * s[0].area_m2 / (s[0].area_m2 + s[1].area_m2)
            far = max(min_side(s[1].room_type), STACKED_FAR_MIN_M)
            if d0 < min_side(s[0].room_type) - 1e-9 or depth - d0 < far - 1e-9:
                return False
    return True


def _area(slots: list[list[ProgRoom]]) -> float:
    return float(sum(r.area_m2 for s in slots for r in s))


def _sides(groups, tail, end_m2: float, rows_m: float, cw: float, rng: np.random.Generator, tries: int = 12):
    """Candidate deals of the slots to the two rows beside the corridor (each keeps their
    order; the tail closes the first row), with the first row's depth and the end room's
    length (the end room spans the corridor and the second row). The lighter row gets the
    next unit (a suite stays on one side; in the later tries, the next slot), with more
    jitter at each try; the rows share rows_m by area; only deals whose rows are deep
    enough for their rooms are yielded."""
    for t in range(tries):
        items = groups if t < tries // 2 else [[s] for g in groups for s in g]
        sides: list[list[list[ProgRoom]]] = [[], []]
        load = [_area(tail), end_m2 / 2]
        for g in items:
            a = _area(g)
            jitter = rng.normal(0, 0.25 * a) if t % (tries // 2) else 0.0
            k = int(load[1] + jitter < load[0]) if load[0] != load[1] else int(rng.integers(2))
            sides[k] += g
            load[k] += a
        sides[0] += tail
        if not sides[0] or not sides[1]:  # an empty row would leave its band of the block unroofed floor
            continue
        db = rows_m / 2
        for _ in range(3):  # the end room's share of the second row's band, from its depth
            da = rows_m * _area(sides[0]) / (_area(sides[0]) + _area(sides[1]) + end_m2 * db / (cw + db))
            db = rows_m - da
        e = end_m2 / (cw + db) if end_m2 else 0.0
        if _row_depth_ok(sides[0], da) and _row_depth_ok(sides[1], db):
            yield sides, da, e


def corridor_layouts(block: Block, units, end_room: bool, cfg: OutlineConfig, rng):
    """Candidate layouts of a corridor block: lists of (room, local (u0, v0, u1, v1)), the
    corridor first (room None). u runs along the block's axis from its open end, v across."""
    groups, end, tail = _slots(units, end_room, cfg, rng)
    x0, y0, x1, y1 = block.rect
    length = (x1 - x0) if block.axis == "x" else (y1 - y0)
    depth, cw = block.depth_m, block.corridor_m
    end_m2 = end.area_m2 if end is not None else 0.0
    if block.shape.rows == 1:  # one row of rooms along a corridor on the block's side
        row = [s for g in groups for s in g] + tail
        candidates = iter([([row, []], depth - cw, 0.0)] if _row_depth_ok(row, depth - cw) else [])
    else:
        candidates = _sides(groups, tail, end_m2, depth - cw, cw, rng)
    for sides, da, e in candidates:
        out = _rows(sides, da, e, length, depth, cw)
        if out is not None:
            if end is not None:
                out.append((end, (length - e, da, length, depth)))
            yield out


def _rows(sides, da: float, e: float, length: float, depth: float, cw: float) -> list[tuple[ProgRoom | None, tuple]] | None:
    """The corridor and the rooms of both rows in the block's local frame, or None when a
    row cannot give its rooms their minimum widths."""
    ls = length - e  # the corridor and the second row stop at the end room
    if ls <= 0 or not sides[0]:
        return None
    out: list[tuple[ProgRoom | None, tuple]] = [(None, (0.0, da, ls, da + cw))]
    for k, (v0, v1, row_len) in enumerate(((0.0, da, length), (da + cw, depth, ls))):
        if not sides[k]:
            continue
        near_v = v1 if k == 0 else v0  # the corridor side of this row
        d = v1 - v0
        areas = [_area([s]) for s in sides[k]]
        # at least its minimum side, and wide enough for its aspect across the row
        mins = [max(min_side(r.room_type) for r in s) if len(s) > 1 else
                max(min_side(s[0].room_type), d / max_aspect(s[0].room_type)) for s in sides[k]]
        widths = _widths(areas, mins, d, row_len)
        if widths is None:
            return None
        u = 0.0
        for s, w in zip(sides[k], widths):
            if len(s) == 1:
                out.append((s[0], (u, v0, u + w, v1)))
            else:  # s[0] on the corridor side, s[1] behind it
                d0 = d * s[0].area_m2 / (s[0].area_m2 + s[1].area_m2)
                if near_v == v1:
                    out += [(s[0], (u, v1 - d0, u + w, v1)), (s[1], (u, v0, u + w, v1 - d0))]
                else:
                    out += [(s[0], (u, v0, u + w, v0 + d0)), (s[1], (u, v0 + d0, u + w, v1))]
            u += w
    return out


def to_block_frame(block: Block, local, flip_v: bool) -> tuple[float, float, float, float]:
    u0, v0, u1, v1 = local
    x0, y0, x1, y1 = block.rect
    depth = block.depth_m
    if flip_v:
        v0, v1 = depth - v1, depth - v0
    if block.axis == "x":
        a0, a1 = (x0 + u0, x0 + u1) if block.near_lo else (x1 - u1, x1 - u0)
        return a0, y0 + v0, a1, y0 + v1
    a0, a1 = (y0 + u0, y0 + u1) if block.near_lo else (y1 - u1, y1 - u0)
    return x0 + v0, a0, x0 + v1, a1
