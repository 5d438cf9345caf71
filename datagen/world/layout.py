"""Floor plans: typed rectangular rooms in a guillotine partition, joined by doors.

A plan is made in three steps: a room programme (which room types, how big), a partition
of the house rectangle into those rooms (a corridor spine with rooms on both sides for
larger houses, a recursive split otherwise), and a spanning tree of doors and open
passages over the room adjacency graph, plus a few extra openings that make loops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# Typical floor area (m^2) per room type: (low, high).
ROOM_AREA_M2: dict[str, tuple[float, float]] = {
    "living_room": (16.0, 28.0),
    "kitchen": (8.0, 14.0),
    "dining_room": (9.0, 15.0),
    "bedroom": (9.0, 15.0),
    "bathroom": (4.0, 7.0),
    "office": (7.0, 11.0),
}
OPEN_PLAN = {"living_room", "dining_room", "kitchen", "corridor"}  # may join by passages
MIN_SIDE_M = {"bathroom": 1.7, "corridor": 1.2}


@dataclass(frozen=True)
class PlanConfig:
    """Parameters of the floor-plan generator."""

    min_rooms: int = 4
    max_rooms: int = 10
    max_extent_m: float = 20.0  # the house fits the small world's 24 m global map with a margin
    corridor_min_rooms: int = 6  # houses this big get a corridor spine ...
    corridor_probability: float = 0.75  # ... this often
    corridor_width_m: tuple[float, float] = (1.2, 1.6)
    wall_height_m: tuple[float, float] = (2.5, 3.0)
    wall_thickness_m: float = 0.12
    door_width_m: tuple[float, float] = (0.8, 1.2)
    door_height_m: tuple[float, float] = (2.0, 2.2)
    passage_width_m: tuple[float, float] = (1.2, 2.4)
    passage_probability: float = 0.6  # open-plan neighbours joined by a passage, not a door
    extra_opening_probability: float = 0.25  # per remaining adjacency: loops in the plan
    max_aspect: float = 2.8  # no room longer than this many times its width (corridor aside)
    # Share of plans whose rooms are laid out by zone (see zoned_order): the public rooms
    # together (living - dining - kitchen), the private ones together with each bathroom
    # after a bedroom. 0: every plan in random room order (the small world).
    zoning: float = 0.0

    def __post_init__(self) -> None:
        if not 2 <= self.min_rooms <= self.max_rooms:
            raise ValueError(f"need 2 <= min_rooms <= max_rooms, got {self.min_rooms}, {self.max_rooms}")
        if not 0 < self.max_extent_m < math.inf:  # that the house fits its world's map: HouseConfig
            raise ValueError(f"max_extent_m must be a finite number > 0, got {self.max_extent_m}")
        for name in ("corridor_width_m", "wall_height_m", "door_width_m", "door_height_m", "passage_width_m"):
            lo, hi = getattr(self, name)
            if not 0 < lo <= hi:
                raise ValueError(f"{name} must be an increasing positive range, got {(lo, hi)}")
        if self.door_height_m[1] >= self.wall_height_m[0]:
            raise ValueError("door_height_m must stay below wall_height_m")
        for name in ("corridor_probability", "passage_probability", "extra_opening_probability", "zoning"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name} must be a probability, got {getattr(self, name)}")


@dataclass
class PlanRoom:
    room_type: str
    x0: float
    y0: float
    x1: float
    y1: float
    zone: str = ""  # zoned plans: "pub", "svc" or "priv" (see datagen/world/zoning.py)
    suite: int = -1  # zoned plans: the bedroom suite the room belongs to (-1: none)

    @property
    def width(self) -> float:
        return self.x1 - self.x0

    @property
    def depth(self) -> float:
        return self.y1 - self.y0


@dataclass
class Opening:
    """A door or passage on the wall line between rooms a and b."""

    kind: str  # "door" | "passage"
    rooms: tuple[int, int]
    axis: str  # "x": the wall runs along x (constant y); "y": along y (constant x)
    line_m: float  # the wall's constant coordinate
    lo_m: float  # the opening's extent along the wall
    hi_m: float
    height_m: float


@dataclass
class Plan:
    width_m: float
    depth_m: float
    wall_height_m: float
    wall_thickness_m: float
    rooms: list[PlanRoom]
    openings: list[Opening] = field(default_factory=list)
    # Zoned plans (datagen/world/zoning.py): the outline's kind ("rect", "L", "U", "T") and
    # the non-overlapping rectangles (x0, y0, x1, y1) it is made of. None: the whole
    # width x depth rectangle, as in the small world.
    outline_kind: str | None = None
    outline_rects: list[tuple[float, float, float, float]] | None = None


def room_programme(n_rooms: int, corridor: bool, rng: np.random.Generator) -> list[str]:
    """Room types of a house: the essentials first, then extras by tendency."""
    types = ["living_room", "kitchen", "bathroom", "bedroom"]
    if corridor:
        types.append("corridor")
    extras = ["bedroom", "dining_room", "bedroom", "office", "bathroom", "bedroom", "dining_room"]
    weights = np.array([3.0, 2.0, 2.0, 1.5, 1.2, 1.0, 0.3])
    while len(types) < n_rooms:
        k = rng.choice(len(extras), p=weights / weights.sum())
        types.append(extras[k])
        if extras[k] == "dining_room":  # one dining room is enough
            weights[[1, 6]] = 0.0
    return types


PUBLIC_ROOMS = ("living_room", "dining_room", "kitchen")


def zoned_order(types: list[str], rng: np.random.Generator) -> list[str]:
    """Room types in zone order: the public rooms in a row (living, dining, kitchen, or
    reversed; the kitchen next to the dining room, or to the living room without one),
    then the private rooms (or the private first), bedrooms with a bathroom after each of
    the first ones and the office at a random place among them. Consecutive rooms end up
    side by side in the partition (a corridor's side, a guillotine half)."""
    public = [t for t in PUBLIC_ROOMS for _ in range(types.count(t))]
    if rng.random() < 0.5:
        public.reverse()
    beds, baths = types.count("bedroom"), types.count("bathroom")
    private: list[str] = []
    for i in range(max(beds, baths)):
        private += ["bedroom"] * (i < beds) + ["bathroom"] * (i < baths)
    for t in types:
        if t not in PUBLIC_ROOMS and t not in ("bedroom", "bathroom", "corridor"):
            private.insert(int(rng.integers(0, len(private) + 1)), t)
    return public + private if rng.random() < 0.5 else private + public


def _areas(types: list[str], rng: np.random.Generator) -> list[float]:
    return [float(rng.uniform(*ROOM_AREA_M2[t])) for t in types]


def _split_strip(types, areas, x0, y0, x1, y1, along_x: bool) -> list[PlanRoom]:
    """Cut a strip into consecutive slices, one per room, proportional to the areas."""
    total = sum(areas)
    rooms, pos = [], x0 if along_x else y0
    for t, a in zip(types, areas):
        if along_x:
            w = (x1 - x0) * a / total
            rooms.append(PlanRoom(t, pos, y0, pos + w, y1))
        else:
            w = (y1 - y0) * a / total
            rooms.append(PlanRoom(t, x0, pos, x1, pos + w))
        pos += w
    return rooms


def _split_recursive(types, areas, x0, y0, x1, y1, rng) -> list[PlanRoom]:
    """Guillotine partition: split the room list in two, cut the longer side to match.

    Among the possible split points, those whose two halves stay compact (a half holding
    m rooms should not be much longer than m times its width) are preferred, at random.
    """
    if len(types) == 1:
        return [PlanRoom(types[0], x0, y0, x1, y1)]
    w, d = x1 - x0, y1 - y0
    total = sum(areas)
    scores = []
    for k in range(1, len(types)):
        frac = sum(areas[:k]) / total
        halves = [(w * frac, d), (w * (1 - frac), d)] if w >= d else [(w, d * frac), (w, d * (1 - frac))]
        badness = max(max(a, b) / min(a, b) / max(m, 1) for (a, b), m in zip(halves, (k, len(types) - k)))
        scores.append(badness)
    weights = np.exp(-2.0 * (np.asarray(scores) - min(scores)))
    k = 1 + int(rng.choice(len(scores), p=weights / weights.sum()))
    frac = sum(areas[:k]) / total
    if w >= d:
        xm = x0 + w * frac
        return _split_recursive(types[:k], areas[:k], x0, y0, xm, y1, rng) + _split_recursive(
            types[k:], areas[k:], xm, y0, x1, y1, rng
        )
    ym = y0 + d * frac
    return _split_recursive(types[:k], areas[:k], x0, y0, x1, ym, rng) + _split_recursive(
        types[k:], areas[k:], x0, ym, x1, y1, rng
    )


def _rooms_ok(rooms: list[PlanRoom], cfg: PlanConfig) -> bool:
    for r in rooms:
        short, long = sorted((r.width, r.depth))
        if short < MIN_SIDE_M.get(r.room_type, 2.4):
            return False
        if r.room_type != "corridor" and long / short > cfg.max_aspect:
            return False
    return True


def _partition(types: list[str], rng: np.random.Generator, cfg: PlanConfig) -> tuple[float, float, list[PlanRoom]]:
    corridor = "corridor" in types
    rest = [t for t in types if t != "corridor"]
    if cfg.zoning > 0 and rng.random() < cfg.zoning:
        rest = zoned_order(rest, rng)
    else:
        order = list(rng.permutation(len(rest)))
        rest = [rest[i] for i in order]
    areas = _areas(rest, rng)
    total = sum(areas)
    aspect = float(rng.uniform(1.0, 1.7))
    if corridor:
        cw = float(rng.uniform(*cfg.corridor_width_m))
        # rooms on two sides of a spine along x: each side is a strip of slices
        k = len(rest) // 2 + int(rng.integers(0, 2)) * (len(rest) % 2)
        sides = [(rest[:k], areas[:k]), (rest[k:], areas[k:])]
        length = float(np.sqrt(total * aspect * 1.3))
        length = min(length, cfg.max_extent_m)
        d_a = sum(sides[0][1]) / length
        d_b = sum(sides[1][1]) / length
        width, depth = length, d_a + cw + d_b
        rooms = _split_strip(*sides[0], 0.0, 0.0, width, d_a, along_x=True)
        rooms.append(PlanRoom("corridor", 0.0, d_a, width, d_a + cw))
        rooms += _split_strip(*sides[1], 0.0, d_a + cw, width, depth, along_x=True)
    else:
        width = min(float(np.sqrt(total * aspect)), cfg.max_extent_m)
        depth = total / width
        rooms = _split_recursive(rest, areas, 0.0, 0.0, width, depth, rng)
    return width, depth, rooms


def shared_edge(a: PlanRoom, b: PlanRoom, eps: float = 1e-6):
    """(axis, line, lo, hi) of the wall segment two rooms share, or None."""
    for first, second in ((a, b), (b, a)):
        if abs(first.x1 - second.x0) < eps:  # a wall at x = const, running along y
            lo, hi = max(a.y0, b.y0), min(a.y1, b.y1)
            if hi - lo > eps:
                return "y", first.x1, lo, hi
        if abs(first.y1 - second.y0) < eps:  # a wall at y = const, running along x
            lo, hi = max(a.x0, b.x0), min(a.x1, b.x1)
            if hi - lo > eps:
                return "x", first.y1, lo, hi
    return None


def _link_weight(ta: str, tb: str) -> float:
    """Lower is preferred in the spanning tree: circulation rooms first, bathrooms last."""
    w = 1.0
    for t in (ta, tb):
        if t in ("corridor", "living_room"):
            w -= 0.35
        if t == "bathroom":
            w += 0.6
    if ta == tb == "bathroom" or {ta, tb} == {"bathroom", "kitchen"}:
        w += 2.0
    return w


def make_opening(i, j, edge, rooms, rng, cfg, wall_t, height, open_plan=OPEN_PLAN) -> Opening | None:
    axis, line, lo, hi = edge
    ta, tb = rooms[i].room_type, rooms[j].room_type
    passage = ta in open_plan and tb in open_plan and rng.random() < cfg.passage_probability
    margin = wall_t / 2 + 0.15
    room_m = hi - lo - 2 * margin
    if passage:
        width = min(float(rng.uniform(*cfg.passage_width_m)), room_m)
        if width < cfg.door_width_m[0]:
            return None
    else:
        width = float(rng.uniform(*cfg.door_width_m))
        if width > room_m:
            width = cfg.door_width_m[0]
        if width > room_m:
            return None
    start = float(rng.uniform(lo + margin, max(lo + margin, hi - margin - width)))
    door_h = height if passage else float(rng.uniform(*cfg.door_height_m))
    return Opening("passage" if passage else "door", (i, j), axis, line, start, start + width, door_h)


def make_plan(rng: np.random.Generator, cfg: PlanConfig | None = None, max_tries: int = 100) -> Plan:
    """A connected floor plan. Retries partitions until every room has a sane shape; if a
    room count keeps failing, the other layout style (corridor or not) is tried, then one
    room fewer (never below min_rooms)."""
    cfg = cfg or PlanConfig()
    n_rooms = int(rng.integers(cfg.min_rooms, cfg.max_rooms + 1))
    corridor = n_rooms >= cfg.corridor_min_rooms and rng.random() < cfg.corridor_probability
    attempts = []
    for n in range(n_rooms, cfg.min_rooms - 1, -1):
        styles = [corridor, not corridor] if n >= cfg.corridor_min_rooms else [False]
        for style in styles:
            attempts.append((n, style))
            for _ in range(max_tries):
                types = room_programme(n, style, rng)
                width, depth, rooms = _partition(types, rng, cfg)
                if max(width, depth) > cfg.max_extent_m or not _rooms_ok(rooms, cfg):
                    continue
                plan = Plan(width, depth, float(rng.uniform(*cfg.wall_height_m)), cfg.wall_thickness_m, rooms)
                if _connect(plan, rng, cfg):
                    return plan
    raise RuntimeError(f"make_plan: no valid plan for (rooms, corridor) in {attempts}, {max_tries} tries each")


def _connect(plan: Plan, rng: np.random.Generator, cfg: PlanConfig) -> bool:
    """Doors on a random spanning tree of the adjacency graph, then some extra openings."""
    rooms = plan.rooms
    edges = []
    for i in range(len(rooms)):
        for j in range(i + 1, len(rooms)):
            e = shared_edge(rooms[i], rooms[j])
            if e is not None and e[3] - e[2] >= cfg.door_width_m[0] + cfg.wall_thickness_m + 0.3:
                w = _link_weight(rooms[i].room_type, rooms[j].room_type) + rng.uniform(0, 0.5)
                edges.append((w, i, j, e))
    return connect_rooms(
        plan, edges, rng, cfg.extra_opening_probability,
        lambda i, j, e: make_opening(i, j, e, rooms, rng, cfg, plan.wall_thickness_m, plan.wall_height_m),
        lambda i, j: "bathroom" not in (rooms[i].room_type, rooms[j].room_type),
    )


def connect_rooms(plan: Plan, edges: list, rng: np.random.Generator, extra_opening_probability: float,
                  opening, loop_ok) -> bool:
    """Openings on a minimum spanning tree of `edges` ((weight, i, j, shared edge), sorted by
    weight here), made by `opening(i, j, edge)` (None: no opening fits there); then, on each
    other edge that `loop_ok(i, j)` allows, an extra opening with `extra_opening_probability`
    (loops in the plan). Appends to plan.openings; False when the tree does not reach every room."""
    rooms = plan.rooms
    edges.sort(key=lambda t: t[0])
    parent = list(range(len(rooms)))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    used = set()
    for _w, i, j, e in edges:
        if find(i) != find(j):
            op = opening(i, j, e)
            if op is None:
                continue
            parent[find(i)] = find(j)
            plan.openings.append(op)
            used.add((i, j))
    if len({find(i) for i in range(len(rooms))}) != 1:
        return False
    for _w, i, j, e in edges:
        if (i, j) not in used and loop_ok(i, j) and rng.random() < extra_opening_probability:
            op = opening(i, j, e)
            if op is not None:
                plan.openings.append(op)
    return True
