"""Guillotine partition of a block into rooms of given areas, with backtracking.

The rooms keep their order: every cut splits the list into a prefix and a suffix, so that
consecutive rooms (a zone order: entry - living - dining - kitchen) end up side by side.
Unlike the small world's split (datagen/world/layout.py), both cut directions are tried,
at random among the more compact ones first, and a cut is undone when a part cannot hold
its rooms (a part narrower than the narrowest side one of its rooms may have, a room
outside its minimum side or aspect), so that small rooms (a toilet, a closet) are not cut
into slivers of a deep block. The areas are targets: a cut may move by up to 20 % of its
share when the exact share leaves no valid partition.
"""

from __future__ import annotations

import numpy as np

Rect = tuple[float, float, float, float]
STRETCH = (0.0, -0.1, 0.1, -0.2, 0.2)  # relative moves of a cut away from the area share
STRETCH_COST = 4.0  # in units of the compactness score: exact shares first


class _Budget:
    def __init__(self, calls: int) -> None:
        self.left = calls


def split_rooms(
    areas: list[float],
    rect: Rect,
    min_side: list[float],
    max_aspect: list[float],
    rng: np.random.Generator,
    calls: int = 400,
) -> list[Rect] | None:
    """One rectangle per room (in order), or None when no partition within `calls` tries
    gives every room at least its minimum side and at most its aspect."""
    return _split(list(areas), rect, list(min_side), list(max_aspect), rng, _Budget(calls))


def _fits(rect: Rect, min_side: float, max_aspect: float) -> bool:
    w, d = rect[2] - rect[0], rect[3] - rect[1]
    short, long = min(w, d), max(w, d)
    return short >= min_side - 1e-9 and long <= max_aspect * short + 1e-9


def _split(areas, rect: Rect, mins, aspects, rng, budget: _Budget) -> list[Rect] | None:
    budget.left -= 1
    if budget.left < 0:
        return None
    if len(areas) == 1:
        return [rect] if _fits(rect, mins[0], aspects[0]) else None
    x0, y0, x1, y1 = rect
    w, d = x1 - x0, y1 - y0
    total = sum(areas)
    options, scores = [], []
    for k in range(1, len(areas)):
        exact = sum(areas[:k]) / total
        for along_x in (True, False):  # a cut across x (at x = const) or across y
            for stretch in STRETCH:  # the areas are targets: a cut may move a little
                frac = exact * (1 + stretch)
                if not 0 < frac < 1:
                    continue
                halves = [(w * frac, d), (w * (1 - frac), d)] if along_x else [(w, d * frac), (w, d * (1 - frac))]
                parts = ((areas[:k], mins[:k]), (areas[k:], mins[k:]))
                # a part is at least as wide as any room in it can be
                if any(min(a, b) < max(m) - 1e-9 for (a, b), (_ar, m) in zip(halves, parts)):
                    continue
                badness = max(max(a, b) / min(a, b) / max(len(p[0]), 1) for (a, b), p in zip(halves, parts))
                options.append((k, along_x, frac))
                scores.append(badness + STRETCH_COST * abs(stretch))
    if not options:
        return None
    weights = np.exp(-2.0 * (np.asarray(scores) - min(scores)))
    order = rng.choice(len(options), size=len(options), replace=False, p=weights / weights.sum())
    for idx in order:
        k, along_x, frac = options[int(idx)]
        if along_x:
            xm = x0 + w * frac
            first, second = (x0, y0, xm, y1), (xm, y0, x1, y1)
        else:
            ym = y0 + d * frac
            first, second = (x0, y0, x1, ym), (x0, ym, x1, y1)
        a = _split(areas[:k], first, mins[:k], aspects[:k], rng, budget)
        if a is None:
            if budget.left < 0:
                return None
            continue
        b = _split(areas[k:], second, mins[k:], aspects[k:], rng, budget)
        if b is not None:
            return a + b
        if budget.left < 0:
            return None
    return None

