"""House outlines of Matterport3D-scale houses: rectangles, L, U and T shapes made of blocks.

An outline is a main bar along x (its blocks side by side: the public block, service and
private blocks) and zero to two wings along y standing on the bar's top edge:

    rect: the bar alone         L: one wing at the bar's left end
    U:    wings at both ends    T: one wing over the bar's middle
          (equally long)

Every block has a role: "pub" (living, dining, kitchen, entry), "svc" (family room,
office, laundry, ...) or "priv" (bedroom suites along a corridor). A wing stands only on
public or service blocks, so that a private wing's corridor starts in the public zone; a
private block in the bar has its corridor's near end on the public side. Block lengths
follow the areas of their rooms; the sampled depths and lengths are kept only when every
arm of the outline protrudes by at least `min_arm_m` and no side exceeds the plan's
`max_extent_m`. Plans are made in this canonical frame, then turned and mirrored at random
(`transform_rect`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

OUTLINE_KINDS = ("rect", "L", "U", "T")
# Blocks per bar: the main bar first (left to right), then the wings (L: at the left end;
# U: left end, right end; T: over the middle). A template needs this many rooms in all.
TEMPLATES: dict[str, tuple[tuple[tuple[tuple[str, ...], ...], int], ...]] = {
    "rect": (((("pub", "priv"),), 0), ((("priv", "pub"),), 0), ((("priv", "pub", "priv"),), 13)),
    "L": (((("pub", "svc"), ("priv",)), 11), ((("pub", "priv"), ("priv",)), 13), ((("svc", "pub"), ("priv",)), 11),
          ((("pub",), ("priv",)), 0), ((("pub", "priv"), ("svc",)), 11)),
    "U": (((("pub", "svc"), ("priv",), ("priv",)), 14), ((("pub",), ("priv",), ("svc",)), 12),
          ((("svc", "pub"), ("priv",), ("priv",)), 14)),
    "T": (((("priv", "pub", "priv"), ("svc",)), 14), ((("pub", "svc"), ("priv",)), 11), ((("pub",), ("priv",)), 0),
          ((("priv", "pub", "svc"), ("priv",)), 14), ((("pub", "priv"), ("svc",)), 11)),
}


@dataclass(frozen=True)
class OutlineConfig:
    """Parameters of the outlines and blocks of the zoned (Matterport3D-scale) plans."""

    shape_weights: tuple[tuple[str, float], ...] = (("rect", 0.2), ("L", 0.3), ("U", 0.25), ("T", 0.25))
    public_depth_m: tuple[float, float] = (6.0, 10.5)  # a public or service block in the main bar
    wing_depth_m: tuple[float, float] = (4.8, 8.0)  # a public or service wing
    private_side_m: tuple[float, float] = (3.0, 4.6)  # a row of rooms beside a corridor
    min_arm_m: float = 3.0  # every wing and arm of an L, U or T protrudes at least this much
    end_room_probability: float = 0.4  # a private block ends in its master bedroom, across the corridor
    single_row_probability: float = 0.5  # a private wing has one row of rooms along its corridor
    stack_probability: float = 0.5  # a suite's closet and bathroom one behind the other
    geometry_tries: int = 40  # depth / position samples per room assignment
    plan_tries: int = 300  # programmes tried before giving up
    kind_tries: int = 25  # programmes tried with one outline kind before another is drawn
    room_count_draws: int = 1  # the room count is the largest of this many uniform draws (2: larger houses likelier)
    # Share of plans whose room types are dealt to the rooms at random once the layout is
    # made (corridors stay; each room keeps its rectangle, a type goes only to a room it
    # fits, suites are dissolved): the zoning's adjacencies undone, for houses zoned
    # otherwise than a model trained on the default ones (the `mp3d_unzoned` world).
    shuffle_room_types: float = 0.0

    def __post_init__(self) -> None:
        names = [k for k, _ in self.shape_weights]
        if not names or any(k not in OUTLINE_KINDS for k in names) or len(set(names)) != len(names):
            raise ValueError(f"shape_weights must name distinct kinds of {OUTLINE_KINDS}, got {names}")
        weights = [w for _, w in self.shape_weights]
        if min(weights) < 0 or sum(weights) <= 0:
            raise ValueError(f"shape_weights must be >= 0 with a positive sum, got {weights}")
        for name in ("public_depth_m", "wing_depth_m", "private_side_m"):
            lo, hi = getattr(self, name)
            if not 0 < lo <= hi:
                raise ValueError(f"{name} must be an increasing positive range, got {(lo, hi)}")
        if self.min_arm_m <= 0:
            raise ValueError(f"min_arm_m must be > 0, got {self.min_arm_m}")
        for name in ("end_room_probability", "single_row_probability", "stack_probability", "shuffle_room_types"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name} must be a probability, got {getattr(self, name)}")
        for name in ("geometry_tries", "plan_tries", "kind_tries", "room_count_draws"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")


@dataclass
class BlockShape:
    """What the geometry needs to know of a block: its room area and how it is cut."""

    role: str  # "pub" | "svc" | "priv"
    area_m2: float  # of its rooms (the corridor aside)
    corridor: bool  # a corridor along the block's axis with rooms on both sides
    end_area_m2: float = 0.0  # a room across the far end of corridor and one row (part of area_m2)
    rows: int = 2  # rows of rooms beside the corridor (1: the corridor along one side)


@dataclass
class Block:
    """A placed block: its rectangle in the canonical frame and the direction of its axis."""

    shape: BlockShape
    bar: int  # 0: the main bar, 1, 2: the wings
    rect: tuple[float, float, float, float]  # x0, y0, x1, y1
    axis: str  # "x" (main bar) or "y" (wing)
    near_lo: bool  # the corridor's open (near) end is at the low end of the axis
    corridor_m: float  # corridor width (0 without one)

    @property
    def depth_m(self) -> float:
        x0, y0, x1, y1 = self.rect
        return y1 - y0 if self.axis == "x" else x1 - x0


def _depth_range(shapes: list[BlockShape], wing: bool, cw: float, cfg: OutlineConfig) -> tuple[float, float]:
    if any(s.corridor for s in shapes):
        lo, hi = cfg.private_side_m
        rows = max(s.rows for s in shapes if s.corridor)
        return rows * lo + cw, rows * hi + cw
    return cfg.wing_depth_m if wing else cfg.public_depth_m


def end_room_width_m(end_area_m2: float, depth: float, cw: float) -> float:
    """Length along the axis of a room across a corridor block's far end: it spans the
    corridor and the row on one side (taken as half the rows' depth)."""
    return end_area_m2 / (cw + (depth - cw) / 2)


def _length(s: BlockShape, depth: float, cw: float) -> float:
    if not s.corridor:
        return s.area_m2 / depth
    # depth x length = rooms + corridor, the corridor stopping at the end room
    e = end_room_width_m(s.end_area_m2, depth, cw) if s.end_area_m2 else 0.0
    return (s.area_m2 - cw * e) / (depth - cw)


def _bar_length(shapes: list[BlockShape], depth: float, cw: float) -> float:
    return float(sum(_length(s, depth, cw) for s in shapes))


def _fit_depth(shapes, depth, rng_m, cw, target_m, at_least: bool) -> float | None:
    """The depth nearest to `depth` within rng_m at which the bar's length is at least (or
    at most) target_m; None if no depth in the range gives that. The length falls as the
    depth grows, so a bisection finds the depth where it equals the target."""
    lo, hi = rng_m
    length = _bar_length(shapes, depth, cw)
    if (length >= target_m) if at_least else (length <= target_m):
        return depth
    end = lo if at_least else hi
    end_len = _bar_length(shapes, end, cw)
    if (end_len < target_m) if at_least else (end_len > target_m):
        return None
    a, b = (end, depth) if at_least else (depth, end)
    for _ in range(30):
        mid = (a + b) / 2
        if (_bar_length(shapes, mid, cw) >= target_m) == at_least:
            a, b = (mid, b) if at_least else (a, mid)
        else:
            a, b = (a, mid) if at_least else (mid, b)
    return a if at_least else b


def _depths(kind, bars, cw, max_extent_m, cfg: OutlineConfig, rng) -> list[float] | None:
    """Bar depths sampled in their ranges, then moved (within them) until every side fits
    max_extent_m and the main bar is long enough to carry its wings with arms to spare."""
    ranges = [_depth_range(b, i > 0, cw, cfg) for i, b in enumerate(bars)]
    depths = [float(rng.uniform(*r)) for r in ranges]
    for i in range(1, len(bars)):  # a wing no longer than the house allows
        d = _fit_depth(bars[i], depths[i], ranges[i], cw, max_extent_m - depths[0], at_least=False)
        if d is None:
            return None
        depths[i] = d
    wings = sum(depths[1:])
    need = {"rect": 0.0, "L": wings + cfg.min_arm_m, "U": wings + cfg.min_arm_m, "T": wings + 2 * cfg.min_arm_m}[kind]
    d0 = _fit_depth(bars[0], depths[0], ranges[0], cw, max_extent_m, at_least=False)
    if d0 is None:
        return None
    d0 = _fit_depth(bars[0], d0, ranges[0], cw, need, at_least=True)
    if d0 is None or _bar_length(bars[0], d0, cw) > max_extent_m + 1e-9:
        return None
    return [d0, *depths[1:]]


def place_blocks(
    kind: str, bars: list[list[BlockShape]], cw: float, max_extent_m: float, cfg: OutlineConfig, rng: np.random.Generator
) -> tuple[list[Block], float, float] | None:
    """Blocks of an outline in the canonical frame and its (width, depth), or None when no
    sampled depths gave a valid outline (arms too short, a side too long)."""
    arm = cfg.min_arm_m
    for _ in range(cfg.geometry_tries):
        depths = _depths(kind, bars, cw, max_extent_m, cfg, rng)
        if depths is None:
            continue
        lengths = [[_length(s, d, cw) for s in b] for b, d in zip(bars, depths)]
        d0, l0 = depths[0], float(sum(lengths[0]))
        wing_l = [sum(w) for w in lengths[1:]]
        if kind == "U":  # both arms of a U equally long: the shorter wing's last block stretched
            for k, w in enumerate(wing_l):
                lengths[1 + k][-1] += max(wing_l) - w
            wing_l = [max(wing_l)] * len(wing_l)
        if l0 > max_extent_m + 1e-9 or d0 > max_extent_m or any(w < arm for w in wing_l):
            continue
        if d0 + max(wing_l, default=0.0) > max_extent_m + 1e-9:
            continue
        cuts = np.concatenate([[0.0], np.cumsum(lengths[0])])
        # x ranges of the wings; each must stand on public / service blocks only
        if kind == "rect":
            wing_x: list[float] = []
        elif kind == "L":
            wing_x = [0.0]
        elif kind == "U":
            wing_x = [0.0, l0 - depths[2]]
        else:  # T: over the middle, arms of at least `arm` on both sides
            lo, hi = arm, l0 - depths[1] - arm
            pub = [i for i, s in enumerate(bars[0]) if s.role != "priv"]
            lo, hi = max(lo, cuts[pub[0]]), min(hi, cuts[pub[-1] + 1] - depths[1])
            if hi < lo:
                continue
            wing_x = [float(rng.uniform(lo, hi))]
        if kind in ("L", "U") and sum(depths[1:]) + arm > l0 + 1e-9:
            continue
        if not all(_on_open_blocks(x, x + depths[1 + k], cuts, bars[0]) for k, x in enumerate(wing_x)):
            continue
        blocks = []
        for i, s in enumerate(bars[0]):
            # a private block's corridor opens towards the public block of the bar
            pub_before = any(t.role != "priv" for t in bars[0][:i])
            cwi = cw if s.corridor else 0.0
            blocks.append(Block(s, 0, (float(cuts[i]), 0.0, float(cuts[i + 1]), d0), "x", pub_before, cwi))
        for k, x in enumerate(wing_x):
            y = d0
            for s, length in zip(bars[1 + k], lengths[1 + k]):
                cwi = cw if s.corridor else 0.0
                blocks.append(Block(s, 1 + k, (x, y, x + depths[1 + k], y + length), "y", True, cwi))
                y += length
        return blocks, l0, d0 + max(wing_l, default=0.0)
    return None


def _on_open_blocks(x0: float, x1: float, cuts: np.ndarray, shapes: list[BlockShape]) -> bool:
    """The wing's span [x0, x1] lies over public and service blocks only (a little overlap
    of a private block's end aside: at most 0.5 m)."""
    for i, s in enumerate(shapes):
        overlap = min(x1, cuts[i + 1]) - max(x0, cuts[i])
        if s.role == "priv" and overlap > 0.5:
            return False
    return True


def outline_rects(blocks: list[Block]) -> list[tuple[float, float, float, float]]:
    """The outline as rectangles that do not overlap: one per bar."""
    out = []
    for bar in sorted({b.bar for b in blocks}):
        rs = [b.rect for b in blocks if b.bar == bar]
        out.append((min(r[0] for r in rs), min(r[1] for r in rs), max(r[2] for r in rs), max(r[3] for r in rs)))
    return out


def transform_rect(rect, width_m: float, depth_m: float, swap: bool, flip_x: bool, flip_y: bool):
    """A rectangle of the canonical frame (width x depth) turned by one of the 8 symmetries
    of the outline: mirrored in x and / or y, then x and y swapped."""
    x0, y0, x1, y1 = rect
    if flip_x:
        x0, x1 = width_m - x1, width_m - x0
    if flip_y:
        y0, y1 = depth_m - y1, depth_m - y0
    if swap:
        x0, y0, x1, y1 = y0, x0, y1, x1
    return float(x0), float(y0), float(x1), float(y1)
