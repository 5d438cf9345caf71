"""Room recipes: which furniture goes where, with the co-occurrence tendencies of DESIGN.md.

Chairs gather around dining tables and desks, toilet and sink share the bathroom, beds
come with nightstands, the couch faces the tv, the kitchen holds oven, sink and
refrigerator, small objects stand on furniture. Every step has a probability and jitter,
and a little clutter lands anywhere, so the layout is a tendency a model must learn.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.world.categories import SEMANTIC_CATEGORIES
from datagen.world.furniture import sample_size
from datagen.world.placement import OPPOSITE, WALL_YAW_DEG, RoomPlacer
from datagen.world.scene import SceneObject

RECIPE_SETS = ("small", "mp3d")


@dataclass(frozen=True)
class FurnishConfig:
    """How rooms are furnished. `recipes` "small": the recipes below, in plan order;
    "mp3d": datagen/world/furnish_mp3d.py (more room types, densities per room type, the
    main rooms first and at most `max_per_house` instances of a category per house)."""

    door_clearance_m: float = 0.9  # kept free on both sides of every opening
    clutter_probability: float = 0.2  # per room: one object somewhere it does not belong
    attempts: int = 30  # rejection-sampling tries per object
    recipes: str = "small"
    clutter_by_room: tuple[tuple[str, float], ...] = ()  # (room type, probability): overrides
    max_per_house: tuple[tuple[str, int], ...] = ()  # (semantic category, most instances per house)

    def __post_init__(self) -> None:
        if self.door_clearance_m < 0:
            raise ValueError(f"door_clearance_m must be >= 0, got {self.door_clearance_m}")
        if not 0 <= self.clutter_probability <= 1:
            raise ValueError(f"clutter_probability must be a probability, got {self.clutter_probability}")
        if self.attempts < 1:
            raise ValueError(f"attempts must be >= 1, got {self.attempts}")
        if self.recipes not in RECIPE_SETS:
            raise ValueError(f"recipes must be one of {RECIPE_SETS}, got {self.recipes!r}")
        for room, p in self.clutter_by_room:
            if not 0 <= p <= 1:
                raise ValueError(f"clutter_by_room[{room!r}] must be a probability, got {p}")
        for category, most in self.max_per_house:
            if category not in SEMANTIC_CATEGORIES:
                raise ValueError(f"max_per_house names {category!r}, not one of {list(SEMANTIC_CATEGORIES)}")
            if most < 0:
                raise ValueError(f"max_per_house[{category!r}] must be >= 0, got {most}")


SMALL_ON_TABLE = {"vase": 0.4, "cup": 0.35, "bottle": 0.3, "book": 0.15}
SMALL_ON_SHELF = {"book": 0.9, "vase": 0.35, "clock": 0.3, "small_plant": 0.2}


def along_wall(obj: SceneObject, side: str) -> float:
    """An object's position along the wall of the given side (x on S/N walls, y on W/E)."""
    return obj.position_m[0] if side in "SN" else obj.position_m[1]


def side_of(obj: SceneObject) -> str:
    """The wall ("S", "N", "W", "E") an object's back is turned to, by its yaw."""
    return min(WALL_YAW_DEG, key=lambda s: abs(((obj.yaw_deg - WALL_YAW_DEG[s]) + 180) % 360 - 180))


def chance(pl: RoomPlacer, prob: float) -> bool:
    """True with probability prob, from the room's generator stream."""
    return pl.rng.random() < prob


def dining_set(pl: RoomPlacer, center_xy, max_len_m: float, chair_p: float = 0.85) -> int | None:
    """A dining table near center_xy with chairs around it, facing it."""
    size = list(sample_size("dining_table", pl.rng))
    size[0] = min(size[0], max_len_m)
    long_x = (pl.x1 - pl.x0) >= (pl.y1 - pl.y0)
    yaw = (0.0 if long_x else 90.0) + float(pl.rng.normal(0, 4))
    table = pl.anywhere("dining_table", tuple(size), center_xy, 0.3, yaw, margin_m=0.75)
    if table is None:
        return None
    t = pl.objects[table]
    rot = np.deg2rad(t.yaw_deg)
    c, s = np.cos(rot), np.sin(rot)
    L, D = t.size_m[0], t.size_m[1]
    seats = []
    n_long = max(1, int(L // 0.6))
    for i in range(n_long):
        lx = -L / 2 + (i + 0.5) * L / n_long
        seats += [(lx, -1, 0.0), (lx, 1, 180.0)]
    seats += [(None, -1, -90.0), (None, 1, 90.0)]  # the two ends
    for lx, sign, face in seats:
        prob = chair_p if lx is not None else chair_p * 0.5
        if not chance(pl, prob):
            continue
        csize = sample_size("chair", pl.rng)
        gap = float(pl.rng.uniform(-0.1, 0.2))  # partly tucked under the table or pulled out
        if lx is None:
            local = (sign * (L / 2 + csize[1] / 2 + gap), 0.0)
        else:
            local = (lx, sign * (D / 2 + csize[1] / 2 + gap))
        xy = (t.position_m[0] + c * local[0] - s * local[1], t.position_m[1] + s * local[0] + c * local[1])
        cyaw = t.yaw_deg + face + float(pl.rng.normal(0, 12))
        if pl.allows("chair") and pl.fits(xy, cyaw, csize, 0.02, ignore={table}):
            pl.add("chair", (*xy, 0.0), cyaw, csize)
    pl.maybe_on_top(table, SMALL_ON_TABLE, 2)
    return table


def desk_set(pl: RoomPlacer, chair_p: float = 0.9, monitor_p: float = 0.4) -> None:
    desk = pl.against_wall("desk")
    if desk is None:
        return
    d = pl.objects[desk]
    rot = np.deg2rad(d.yaw_deg)
    csize = sample_size("chair", pl.rng)
    off = d.size_m[1] / 2 + csize[1] / 2 + float(pl.rng.uniform(-0.1, 0.15))
    xy = (d.position_m[0] - np.sin(rot) * off, d.position_m[1] + np.cos(rot) * off)
    cyaw = d.yaw_deg + 180.0 + float(pl.rng.normal(0, 15))
    if chance(pl, chair_p) and pl.allows("chair") and pl.fits(xy, cyaw, csize, 0.02, ignore={desk}):
        pl.add("chair", (*xy, 0.0), cyaw, csize)
    if chance(pl, monitor_p):
        pl.on_top(desk, "monitor")
    pl.maybe_on_top(desk, {"book": 0.4, "cup": 0.3, "bottle": 0.15, "small_plant": 0.1}, 2)


def shelf(pl: RoomPlacer, kind: str = "shelf", items: dict[str, float] = SMALL_ON_SHELF, most: int = 4) -> None:
    """A shelf against a wall with up to `most` of `items` (kind: probability) on it."""
    s = pl.against_wall(kind)
    if s is not None:
        pl.maybe_on_top(s, items, most)


def coffee_table(pl: RoomPlacer, couch: int, items: dict[str, float]) -> None:
    """A coffee table 0.45 m in front of the couch, up to two of `items` on it."""
    c = pl.objects[couch]
    rot = np.deg2rad(c.yaw_deg)
    off = c.size_m[1] / 2 + 0.45
    center = (c.position_m[0] - np.sin(rot) * off, c.position_m[1] + np.cos(rot) * off)
    ct = pl.anywhere("coffee_table", None, center, 0.1, c.yaw_deg, margin_m=0.3)
    if ct is not None:
        pl.maybe_on_top(ct, items, 2)


def bed_with_nightstands(pl: RoomPlacer, on_nightstand: dict[str, float]) -> None:
    """A bed against a wall (97 %), a nightstand on each side (75 % each) with one of
    `on_nightstand` on it at most."""
    bed = pl.against_wall("bed", jitter_m=0.5) if chance(pl, 0.97) else None
    if bed is None:
        return
    b = pl.objects[bed]
    side = side_of(b)
    along = along_wall(b, side)
    for sign in (-1, 1):
        if chance(pl, 0.75):
            ns_size = sample_size("nightstand", pl.rng)
            a = along + sign * (b.size_m[0] / 2 + ns_size[0] / 2 + 0.05)
            ns = pl.against_wall("nightstand", side, a, ns_size, jitter_m=0.02)
            if ns is not None:
                pl.maybe_on_top(ns, on_nightstand, 1)


def living_room(pl: RoomPlacer) -> None:
    couch = pl.against_wall("couch") if chance(pl, 0.9) else None
    if couch is not None:
        side = side_of(pl.objects[couch])
        opp, along = OPPOSITE[side], along_wall(pl.objects[couch], side)
        r = pl.rng.random()
        if r < 0.9:  # the tv faces the couch: on a stand, else on the wall, else anywhere
            stand = pl.against_wall("tv_stand", opp, along) if r < 0.6 else None
            if stand is not None:
                pl.on_top(stand, "tv")
                pl.maybe_on_top(stand, {"vase": 0.2, "book": 0.2}, 1)
            elif pl.on_wall("tv", float(pl.rng.uniform(0.8, 1.2)), opp, along) is None:
                stand = pl.against_wall("tv_stand")
                if stand is not None:
                    pl.on_top(stand, "tv")
        if chance(pl, 0.6):
            coffee_table(pl, couch, {"vase": 0.3, "cup": 0.3, "book": 0.3, "bottle": 0.1})
    elif chance(pl, 0.4):
        stand = pl.against_wall("tv_stand")
        if stand is not None:
            pl.on_top(stand, "tv")
    if chance(pl, 0.35):
        pl.against_wall("armchair")
    if chance(pl, 0.55):
        pl.in_corner("potted_plant")
    if chance(pl, 0.4):
        shelf(pl)
    if chance(pl, 0.3):
        st = pl.against_wall("side_table")
        if st is not None:
            pl.maybe_on_top(st, {"vase": 0.4, "small_plant": 0.3, "clock": 0.2, "book": 0.2}, 1)
    if chance(pl, 0.2):
        pl.on_wall("wall_clock", float(pl.rng.uniform(1.7, 2.0)))
    if (pl.x1 - pl.x0) * (pl.y1 - pl.y0) > 20 and chance(pl, 0.2):
        dining_set(pl, ((pl.x0 + pl.x1) / 2, (pl.y0 + pl.y1) / 2), 1.4)


def run_along_walls(pl: RoomPlacer, modules: list[str]) -> dict[str, int]:
    """Kitchen modules side by side with their backs to the walls: each slides along the
    current wall until it fits, and the run turns to the next wall when one is full."""
    sides = list(pl.rng.permutation(list(WALL_YAW_DEG)))
    placed: dict[str, int] = {}
    wall, pos = 0, None
    for kind in modules:
        size = list(sample_size(kind, pl.rng))
        size[1] = 0.62 if kind != "refrigerator" else size[1]  # one counter depth for the run
        while wall < len(sides):
            side = str(sides[wall])
            lo, hi = pl.wall_span(side)
            pos = lo + 0.02 if pos is None else pos
            if kind == "counter":
                size[0] = float(np.clip(hi - pos - 0.05, 0.6, size[0]))
            while pos + size[0] <= hi:
                xy = pl.wall_pose(side, pos + size[0] / 2, size[1])
                if pl.allows(kind) and pl.fits(xy, WALL_YAW_DEG[side], size, 0.0):
                    placed.setdefault(kind, pl.add(kind, (*xy, 0.0), WALL_YAW_DEG[side], tuple(size)))
                    pos += size[0] + 0.005
                    break
                pos += 0.1
            else:
                wall, pos = wall + 1, None
                continue
            break
    return placed


def kitchen_run(pl: RoomPlacer) -> None:
    """Counters with an oven and a refrigerator along the walls, a sink and small things on
    the counters, a refrigerator elsewhere when the run had no room for it."""
    modules = ["counter"]
    if chance(pl, 0.9):
        modules.insert(int(pl.rng.integers(0, 2)), "oven")
        modules.append("counter")
    if chance(pl, 0.9):
        modules.insert(0 if chance(pl, 0.5) else len(modules), "refrigerator")
    placed = run_along_walls(pl, modules)
    counters = [o.object_id for o in pl.objects if o.kind == "counter" and o.room_id == pl.room_id]
    if counters and chance(pl, 0.92):
        pl.on_top(counters[0], "kitchen_sink")
    for c in counters:
        pl.maybe_on_top(c, {"cup": 0.5, "bottle": 0.5, "small_plant": 0.1, "vase": 0.05}, 3)
    if "refrigerator" not in placed and chance(pl, 0.5):
        pl.against_wall("refrigerator")


def kitchen(pl: RoomPlacer) -> None:
    """The kitchen run, and in a kitchen over 10 m^2 a small table with chairs (35 %)."""
    kitchen_run(pl)
    if (pl.x1 - pl.x0) * (pl.y1 - pl.y0) > 10 and chance(pl, 0.35):
        dining_set(pl, ((pl.x0 + pl.x1) / 2, (pl.y0 + pl.y1) / 2), 1.3, 0.7)


def dining_room(pl: RoomPlacer) -> None:
    if chance(pl, 0.95):
        dining_set(pl, ((pl.x0 + pl.x1) / 2, (pl.y0 + pl.y1) / 2), 2.0)
    if chance(pl, 0.4):
        pl.in_corner("potted_plant")
    if chance(pl, 0.4):
        cab = pl.against_wall("cabinet")
        if cab is not None:
            pl.maybe_on_top(cab, {"vase": 0.4, "clock": 0.3, "bottle": 0.3, "book": 0.2}, 2)
    if chance(pl, 0.2):
        pl.on_wall("wall_clock", float(pl.rng.uniform(1.7, 2.0)))


def bedroom(pl: RoomPlacer) -> None:
    bed_with_nightstands(pl, {"book": 0.35, "clock": 0.3, "cup": 0.15, "bottle": 0.1, "small_plant": 0.1})
    if chance(pl, 0.6):
        pl.against_wall("wardrobe")
    if chance(pl, 0.35):
        dr = pl.against_wall("dresser")
        if dr is not None:
            if chance(pl, 0.35):
                pl.on_top(dr, "tv")
            pl.maybe_on_top(dr, {"vase": 0.2, "book": 0.2, "clock": 0.15}, 1)
    if chance(pl, 0.25):
        desk_set(pl, 0.85, 0.2)
    if chance(pl, 0.2):
        pl.in_corner("potted_plant")
    if chance(pl, 0.06):
        pl.on_wall("tv", float(pl.rng.uniform(0.9, 1.3)))


def bathroom(pl: RoomPlacer) -> None:
    if chance(pl, 0.95):
        pl.against_wall("toilet")
    if chance(pl, 0.9):
        van = pl.against_wall("vanity")
        if van is not None:
            if chance(pl, 0.95):
                pl.on_top(van, "bathroom_sink")
            pl.maybe_on_top(van, {"bottle": 0.5, "cup": 0.2, "small_plant": 0.1}, 2)
    if chance(pl, 0.5):
        pl.against_wall("bathtub")


def office(pl: RoomPlacer, plant_p: float = 0.4, couch_p: float | None = 0.15) -> None:
    """A desk with its chair, shelves, sometimes a plant, a couch (None: never, and no draw
    for it), a cabinet, a clock."""
    if chance(pl, 0.95):
        desk_set(pl)
    if chance(pl, 0.7):
        shelf(pl)
    if chance(pl, plant_p):
        pl.in_corner("potted_plant")
    if couch_p is not None and chance(pl, couch_p):
        pl.against_wall("couch")
    if chance(pl, 0.3):
        pl.against_wall("cabinet")
    if chance(pl, 0.2):
        pl.on_wall("wall_clock", float(pl.rng.uniform(1.7, 2.0)))


def corridor(pl: RoomPlacer) -> None:
    if chance(pl, 0.25):
        pl.in_corner("potted_plant")
    if chance(pl, 0.25):
        cab = pl.against_wall("cabinet", size_m=(1.0, 0.35, 0.85))
        if cab is not None:
            pl.maybe_on_top(cab, {"vase": 0.4, "clock": 0.3, "book": 0.2}, 1)
    if chance(pl, 0.1):
        pl.on_wall("wall_clock", float(pl.rng.uniform(1.7, 2.0)))


RECIPES = {
    "living_room": living_room, "kitchen": kitchen, "dining_room": dining_room, "bedroom": bedroom,
    "bathroom": bathroom, "office": office, "corridor": corridor,
}
CLUTTER = ("chair", "potted_plant", "small_plant", "cup", "bottle", "book", "vase")


def clutter(pl: RoomPlacer) -> None:
    """One object somewhere unusual: on a free surface if it is small, else on the floor."""
    kind = str(pl.rng.choice(CLUTTER))
    if kind in ("chair", "potted_plant"):
        pl.anywhere(kind, margin_m=0.4) if kind == "chair" else pl.in_corner(kind)
        return
    hosts = [o.object_id for o in pl.objects if o.room_id == pl.room_id and o.support_id is None and o.kind in (
        "counter", "cabinet", "nightstand", "dresser", "desk", "coffee_table", "side_table", "tv_stand", "shelf", "dining_table", "vanity")]
    if hosts:
        pl.on_top(int(pl.rng.choice(hosts)), kind)


def furnish_room(pl: RoomPlacer, room_type: str, cfg: FurnishConfig) -> None:
    RECIPES[room_type](pl)
    if pl.rng.random() < cfg.clutter_probability:
        clutter(pl)
