"""Zoned floor plans of Matterport3D-scale houses: programme, outline blocks, rooms, doors.

    plan = make_zoned_plan(rng, PlanConfig(min_rooms=8, max_rooms=25, max_extent_m=23.0), OutlineConfig())

A plan is made in four steps: a room programme (datagen/world/programme.py: the rooms by
zone and suite), an outline of blocks with roles (datagen/world/outline.py: rect, L, U,
T), the rooms of each block, and the doors.

- A public or service block is cut by a guillotine partition (datagen/world/
  guillotine.py), its rooms in zone order, so that consecutive rooms (entry - living -
  dining - kitchen - family room) end up side by side.
- A private block of two or more units has a corridor along its axis (datagen/world/
  corridor_block.py), open at the end that faces the public zone (it must be able to
  open onto one of its rooms) and closed at the other: a dead end, or the master bedroom
  across the corridor's far end. Bedroom suites line both sides.
- Doors follow a spanning tree of the adjacency graph whose weights encode the zones
  (bathrooms open onto a bedroom of their suite or a corridor, closets onto bedrooms,
  dining onto kitchen, ...), with random jitter so that these are tendencies; then extra
  openings between public rooms and corridors make loops.
"""

from __future__ import annotations

import numpy as np

from datagen.world.corridor_block import corridor_layouts, max_aspect, min_side, to_block_frame
from datagen.world.guillotine import split_rooms
from datagen.world.layout import Plan, PlanConfig, PlanRoom, connect_rooms, make_opening, shared_edge
from datagen.world.outline import TEMPLATES, Block, BlockShape, OutlineConfig, outline_rects, place_blocks, transform_rect
from datagen.world.programme import Programme, ProgRoom, make_programme

OPEN_PLAN = frozenset({"living_room", "dining_room", "kitchen", "family_room", "entryway", "corridor"})
LOOP_TYPES = OPEN_PLAN  # extra openings (loops) only between these
# Spanning-tree weights of the zoned plans (lower: preferred); pairs not listed get
# UNLISTED_PRIVATE_WEIGHT when a private or wet room takes part, else UNLISTED_WEIGHT.
PAIR_WEIGHT: dict[frozenset[str], float] = {
    frozenset(p): w
    for p, w in [
        (("dining_room", "kitchen"), 0.2), (("living_room", "dining_room"), 0.4), (("kitchen", "family_room"), 0.4),
        (("living_room", "entryway"), 0.3), (("corridor", "entryway"), 0.4), (("corridor",), 0.1),
        (("corridor", "living_room"), 0.5), (("corridor", "family_room"), 0.6), (("corridor", "kitchen"), 0.8),
        (("corridor", "dining_room"), 0.9), (("living_room", "family_room"), 0.6), (("living_room", "kitchen"), 0.7),
        (("family_room", "dining_room"), 0.7), (("entryway", "dining_room"), 0.9), (("entryway", "kitchen"), 1.0),
        (("entryway", "family_room"), 0.9),
        (("corridor", "bedroom"), 0.5), (("corridor", "bathroom"), 0.7), (("bedroom", "bathroom"), 1.0),
        (("bedroom", "closet"), 0.8), (("corridor", "closet"), 1.0), (("entryway", "closet"), 0.7),
        (("corridor", "toilet"), 0.7), (("entryway", "toilet"), 0.6), (("living_room", "toilet"), 1.0),
        (("family_room", "toilet"), 1.0), (("kitchen", "laundry"), 0.7), (("corridor", "laundry"), 0.7),
        (("family_room", "laundry"), 1.2), (("utility_room", "laundry"), 0.8), (("utility_room", "kitchen"), 0.9),
        (("utility_room", "corridor"), 0.8), (("office", "corridor"), 0.7), (("office", "entryway"), 0.8),
        (("office", "living_room"), 0.9), (("office", "family_room"), 1.0), (("bedroom", "living_room"), 2.0),
        (("bedroom", "family_room"), 2.0),
        (("garage", "laundry"), 0.6), (("garage", "utility_room"), 0.7), (("garage", "kitchen"), 0.9),
        (("garage", "entryway"), 0.8), (("garage", "corridor"), 0.8), (("garage", "family_room"), 1.2),
    ]
}
PRIVATE_OR_WET = frozenset({"bedroom", "bathroom", "toilet", "closet", "laundry", "utility_room"})
UNLISTED_WEIGHT, UNLISTED_PRIVATE_WEIGHT = 1.5, 3.0
SAME_SUITE_BONUS = 0.6


def _contiguous_chunks(units: list[list[ProgRoom]], k: int, rng: np.random.Generator) -> list[list[list[ProgRoom]]] | None:
    """Units cut into k (<= 2) consecutive chunks of similar area, each with a bedroom, the
    cut at random among the more balanced ones; None when no cut leaves both a bedroom."""
    if k == 1:
        return [units]
    beds = np.cumsum([any(r.room_type == "bedroom" for r in u) for u in units])
    cuts = [c for c in range(1, len(units)) if beds[c - 1] >= 1 and beds[-1] - beds[c - 1] >= 1]
    if not cuts:
        return None
    areas = np.array([sum(r.area_m2 for r in u) for u in units])
    cum = np.cumsum(areas)
    diff = np.abs(cum[np.asarray(cuts) - 1] - areas.sum() / 2) / areas.sum()
    w = np.exp(-diff / 0.08)
    cut = cuts[int(rng.choice(len(cuts), p=w / w.sum()))]
    return [units[:cut], units[cut:]]


def _assign(prog: Programme, template, rng: np.random.Generator) -> list[list[tuple[str, list[list[ProgRoom]]]]] | None:
    """Per bar, per block: (role, units), or None when the programme does not fill the template."""
    roles = [r for bar in template for r in bar]
    n_priv, has_svc = roles.count("priv"), "svc" in roles
    if (has_svc and len(prog.service) < 2) or n_priv > len(prog.private) or n_priv > 2:
        return None
    public = list(prog.public) + ([] if has_svc else list(prog.service))
    if rng.random() < 0.5:
        public.reverse()
    service = list(prog.service) if rng.random() < 0.5 else list(reversed(prog.service))
    chunked = _contiguous_chunks(prog.private, n_priv, rng) if n_priv else []
    if chunked is None:
        return None
    chunks = iter(chunked)
    out = []
    for bar in template:
        blocks = []
        for role in bar:
            if role == "pub":
                blocks.append((role, [[r] for r in public]))
            elif role == "svc":
                blocks.append((role, [[r] for r in service]))
            else:
                blocks.append((role, next(chunks)))
        out.append(blocks)
    return out


def _block_rooms(block: Block, units, end_room: bool, cfg: OutlineConfig, pcfg: PlanConfig, open_rooms: list[PlanRoom],
                 rng) -> list[PlanRoom] | None:
    """The rooms of one block, or None. A corridor block takes the first candidate layout
    whose corridor can open onto one of `open_rooms` (the public and service rooms placed
    so far): its open end must not fall on the wall between two of them."""
    role = block.shape.role
    if block.shape.corridor:
        for parts in corridor_layouts(block, units, end_room, cfg, rng):
            flip = bool(rng.random() < 0.5)
            for f in (flip, not flip):
                rooms = []
                for r, local in parts:
                    rect = to_block_frame(block, local, f)
                    if r is None:
                        rooms.append(PlanRoom("corridor", *rect, zone=role))
                    else:
                        rooms.append(PlanRoom(r.room_type, *rect, zone=role, suite=r.suite))
                if any(_door_edge(rooms[0], o, pcfg) for o in open_rooms):
                    return rooms
        return None
    flat = [r for u in units for r in u]
    rects = split_rooms([r.area_m2 for r in flat], block.rect, [min_side(r.room_type) for r in flat],
                        [max_aspect(r.room_type) for r in flat], rng)
    if rects is None:
        return None
    return [PlanRoom(r.room_type, *rect, zone=role, suite=r.suite) for r, rect in zip(flat, rects)]


def _rooms_ok(rooms: list[PlanRoom]) -> bool:
    return all(_fits(r, r.room_type) for r in rooms)


def _door_edge(a: PlanRoom, b: PlanRoom, cfg: PlanConfig):
    e = shared_edge(a, b)
    if e is not None and e[3] - e[2] >= cfg.door_width_m[0] + cfg.wall_thickness_m + 0.3:
        return e
    return None


def _corridors_open(rooms: list[PlanRoom], cfg: PlanConfig) -> bool:
    """Every corridor can open onto the public or service zone or onto another corridor."""
    for i, r in enumerate(rooms):
        if r.room_type != "corridor":
            continue
        if not any(j != i and (o.zone != "priv" or o.room_type == "corridor") and _door_edge(r, o, cfg)
                   for j, o in enumerate(rooms)):
            return False
    return True


def link_weight(a: PlanRoom, b: PlanRoom) -> float:
    """Spanning-tree weight of an opening between two rooms (lower: preferred)."""
    pair = frozenset((a.room_type, b.room_type))
    if pair in PAIR_WEIGHT:
        w = PAIR_WEIGHT[pair]
    else:
        w = UNLISTED_PRIVATE_WEIGHT if pair & PRIVATE_OR_WET else UNLISTED_WEIGHT
    if a.suite >= 0 and a.suite == b.suite:
        w -= SAME_SUITE_BONUS
    return w


def _shuffle_types(rooms: list[PlanRoom], rng: np.random.Generator, tries: int = 30) -> bool:
    """Deal the room types of the rooms other than corridors to those rooms at random
    (OutlineConfig.shuffle_room_types): the types in random order, the most demanding
    (largest minimum side) first, each to a random room among those left that it fits
    (minimum side, aspect); suites are dissolved and zones cleared (an unzoned plan's "",
    so that the house's room_zones meta does not call a dealt bedroom public). False (the
    rooms untouched) when `tries` deals all end with a type that fits no room left."""
    idx = [i for i, r in enumerate(rooms) if r.room_type != "corridor"]
    types = [rooms[i].room_type for i in idx]
    for _ in range(tries):
        order = sorted(rng.permutation(len(types)), key=lambda k: -min_side(types[k]))
        left, dealt = list(idx), {}
        for k in order:
            fit = [i for i in left if _fits(rooms[i], types[k])]
            if not fit:
                break
            i = fit[int(rng.integers(len(fit)))]
            left.remove(i)
            dealt[i] = types[k]
        else:
            for i, t in dealt.items():
                rooms[i].room_type, rooms[i].suite = t, -1
            for r in rooms:
                r.zone = ""
            return True
    return False


def _fits(room: PlanRoom, room_type: str) -> bool:
    short, long = sorted((room.width, room.depth))
    return short >= min_side(room_type) - 1e-9 and long / short <= max_aspect(room_type) + 1e-9


def connect_zoned(plan: Plan, rng: np.random.Generator, cfg: PlanConfig) -> bool:
    """Doors on a minimum spanning tree of the jittered zone weights, then loops."""
    rooms = plan.rooms
    edges = []
    for i in range(len(rooms)):
        for j in range(i + 1, len(rooms)):
            e = _door_edge(rooms[i], rooms[j], cfg)
            if e is not None:
                edges.append((link_weight(rooms[i], rooms[j]) + rng.uniform(0, 0.5), i, j, e))
    return connect_rooms(
        plan, edges, rng, cfg.extra_opening_probability,
        lambda i, j, e: make_opening(i, j, e, rooms, rng, cfg, plan.wall_thickness_m, plan.wall_height_m, OPEN_PLAN),
        lambda i, j: rooms[i].room_type in LOOP_TYPES and rooms[j].room_type in LOOP_TYPES,
    )


def _try_plan(kind: str, n_rooms: int, rng: np.random.Generator, cfg: PlanConfig, ocfg: OutlineConfig) -> Plan | None:
    templates = [t for t, smallest in TEMPLATES[kind] if n_rooms >= smallest]
    if not templates:
        return None
    template = templates[int(rng.integers(len(templates)))]
    n_priv = sum(r == "priv" for bar in template for r in bar)
    prog = make_programme(max(n_rooms - n_priv, 4), rng)
    assigned = _assign(prog, template, rng)
    if assigned is None:
        return None
    shapes, ends = [], []
    for b, bar in enumerate(assigned):
        row = []
        for role, units in bar:
            area = sum(r.area_m2 for u in units for r in u)
            corridor = role == "priv" and len(units) >= 2 and sum(len(u) for u in units) >= 3
            rows = 1 if corridor and b > 0 and rng.random() < ocfg.single_row_probability else 2
            end = corridor and rows == 2 and len(units) >= 3 and rng.random() < ocfg.end_room_probability
            end_area = max((r.area_m2 for u in units for r in u if r.room_type == "bedroom"), default=0.0) if end else 0.0
            row.append(BlockShape(role, area, corridor, end_area, rows))
            ends.append(end and end_area > 0)
        shapes.append(row)
    cw = float(rng.uniform(*cfg.corridor_width_m))
    placed = place_blocks(kind, shapes, cw, cfg.max_extent_m, ocfg, rng)
    if placed is None:
        return None
    blocks, width, depth = placed
    units_flat = [units for bar in assigned for _role, units in bar]
    rooms: list[PlanRoom] = []
    # the public and service blocks first: the corridors open onto their rooms
    for block, units, end in sorted(zip(blocks, units_flat, ends), key=lambda t: t[0].shape.role == "priv"):
        br = _block_rooms(block, units, end, ocfg, cfg, [r for r in rooms if r.zone != "priv"], rng)
        if br is None:
            return None
        rooms += br
    if not cfg.min_rooms <= len(rooms) <= cfg.max_rooms:
        return None
    swap, fx, fy = (bool(v) for v in rng.random(3) < 0.5)
    for r in rooms:
        r.x0, r.y0, r.x1, r.y1 = transform_rect((r.x0, r.y0, r.x1, r.y1), width, depth, swap, fx, fy)
    parts = [transform_rect(p, width, depth, swap, fx, fy) for p in outline_rects(blocks)]
    if swap:
        width, depth = depth, width
    if not _rooms_ok(rooms) or not _corridors_open(rooms, cfg):
        return None
    # no draw at all without the option: the default worlds' random streams stay as they were
    if ocfg.shuffle_room_types > 0 and rng.random() < ocfg.shuffle_room_types and not _shuffle_types(rooms, rng):
        return None
    plan = Plan(width, depth, float(rng.uniform(*cfg.wall_height_m)), cfg.wall_thickness_m, rooms,
                outline_kind=kind, outline_rects=parts)
    return plan if connect_zoned(plan, rng, cfg) else None


def make_zoned_plan(rng: np.random.Generator, cfg: PlanConfig, ocfg: OutlineConfig) -> Plan:
    """A connected zoned plan of min_rooms..max_rooms rooms (corridors included). The room
    count is drawn once (the largest of `room_count_draws` uniform draws) and the outline's kind by `shape_weights`; a kind that fails
    `kind_tries` times in a row is drawn anew, and a room count that keeps failing is
    lowered by one (never below min_rooms)."""
    kinds = [k for k, _ in ocfg.shape_weights]
    w = np.array([w for _, w in ocfg.shape_weights])
    n_rooms = int(rng.integers(cfg.min_rooms, cfg.max_rooms + 1, size=ocfg.room_count_draws).max())
    per_count = max(1, ocfg.plan_tries // 4)
    tried = []
    kind = ""
    for attempt in range(ocfg.plan_tries):
        if attempt and attempt % per_count == 0 and n_rooms > cfg.min_rooms:
            n_rooms -= 1
        if attempt % ocfg.kind_tries == 0:
            kind = kinds[int(rng.choice(len(kinds), p=w / w.sum()))]
        tried.append(n_rooms)
        plan = _try_plan(kind, n_rooms, rng, cfg, ocfg)
        if plan is not None:
            return plan
    raise RuntimeError(f"make_zoned_plan: no valid plan in {ocfg.plan_tries} tries (room counts {sorted(set(tried))})")
