"""Room recipes of the Matterport3D-scale world: more room types, densities per room type.

The small world's recipes (datagen/world/furnish.py) furnish its living rooms, kitchens,
bathrooms and offices here too (its dining room with a table fitted to the room), with the same co-occurrence tendencies
(chairs around tables and desks, toilet beside the sink, couch facing the tv, ...). New
here: family rooms, half baths ("toilet"), closets, laundries, entryways, utility rooms,
and bedrooms and corridors with fewer plants and screens, since a large house has many.

Instance counts follow real homes, not the room count: rooms are furnished main rooms
first (living room, kitchen, dining room, family room, the bedrooms from the largest),
and a house holds at most `FurnishConfig.max_per_house` instances of a category, so that
the tenth room does not bring a second television. The targets stay in their rooms, so that
a house holds few, clustered instances: chairs at the dining table and the office desk (the
kitchen or living room seats the house only without a dining room), one couch, tv and plant
cluster in the living area, hardly a plant or a screen in bedrooms and none in corridors.
Clutter (a small object where it does not belong) has a probability per room type.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from datagen.world.furnish import (
    FurnishConfig,
    along_wall,
    bathroom,
    bed_with_nightstands,
    chance,
    coffee_table,
    desk_set,
    dining_set,
    kitchen_run,
    run_along_walls,
    shelf,
    side_of,
)
from datagen.world.furnish import office as _office
from datagen.world.placement import OPPOSITE, RoomPlacer
from datagen.world.scene import SceneObject

# Furnishing order: the rooms that define a home first, so that caps bind in the others.
PRIORITY = ("living_room", "kitchen", "dining_room", "family_room", "bedroom", "bathroom", "office", "toilet",
            "entryway", "laundry", "utility_room", "garage", "closet", "corridor")
# Clutter here is small things only: a chair or a plant dropped anywhere would scatter the
# targets that the recipes keep in their rooms (chairs at tables and desks, plants in the
# public rooms).
CLUTTER_MP3D = ("cup", "bottle", "book", "vase")
CLUTTER_HOSTS = ("counter", "cabinet", "nightstand", "dresser", "desk", "coffee_table", "side_table", "tv_stand", "shelf",
                 "dining_table", "vanity")
SMALL_IN_STORAGE = {"book": 0.4, "bottle": 0.3, "vase": 0.15, "cup": 0.1}


def _couch_facing_tv(pl: RoomPlacer, couch_p: float, tv_p: float, stand_p: float) -> int | None:
    """A couch against a wall and, with tv_p, a tv facing it (on a stand or the wall; on a
    stand elsewhere when the opposite wall has no room)."""
    couch = pl.against_wall("couch") if chance(pl, couch_p) else None
    if couch is None:
        return None
    side = side_of(pl.objects[couch])
    opp, along = OPPOSITE[side], along_wall(pl.objects[couch], side)
    if chance(pl, tv_p):
        stand = pl.against_wall("tv_stand", opp, along) if chance(pl, stand_p) else None
        if stand is not None:
            pl.on_top(stand, "tv")
        elif pl.on_wall("tv", float(pl.rng.uniform(0.8, 1.2)), opp, along) is None:
            stand = pl.against_wall("tv_stand")  # no room opposite: a stand where it fits
            if stand is not None:
                pl.on_top(stand, "tv")
    return couch


def living_room(pl: RoomPlacer, eat_in: bool = False) -> None:
    """The couch facing the tv, a coffee table, an armchair now and then, the house's
    plants; a dining table only in a house without a dining room (`eat_in`)."""
    couch = _couch_facing_tv(pl, 0.92, 0.9, 0.6)
    if couch is not None and chance(pl, 0.6):
        coffee_table(pl, couch, {"vase": 0.3, "cup": 0.3, "book": 0.3, "bottle": 0.1})
    if chance(pl, 0.04):
        pl.against_wall("armchair")
    if chance(pl, 0.6):
        pl.in_corner("potted_plant")
    if chance(pl, 0.4):
        shelf(pl)
    if chance(pl, 0.3):
        st = pl.against_wall("side_table")
        if st is not None:
            pl.maybe_on_top(st, {"vase": 0.4, "small_plant": 0.3, "clock": 0.2, "book": 0.2}, 1)
    if chance(pl, 0.2):
        pl.on_wall("wall_clock", float(pl.rng.uniform(1.7, 2.0)))
    if eat_in and (pl.x1 - pl.x0) * (pl.y1 - pl.y0) > 20 and chance(pl, 0.3):
        dining_set(pl, ((pl.x0 + pl.x1) / 2, (pl.y0 + pl.y1) / 2), 1.4)


def kitchen(pl: RoomPlacer, eat_in: bool = False) -> None:
    """The small world's kitchen run (counters, oven, refrigerator, sink); its table and
    chairs only in a house without a dining room (`eat_in`)."""
    kitchen_run(pl)
    if eat_in and (pl.x1 - pl.x0) * (pl.y1 - pl.y0) > 10 and chance(pl, 0.6):
        dining_set(pl, ((pl.x0 + pl.x1) / 2, (pl.y0 + pl.y1) / 2), 1.3, 0.7)


def clutter(pl: RoomPlacer) -> None:
    """One small object on a free surface of the room (none without one)."""
    kind = str(pl.rng.choice(CLUTTER_MP3D))
    hosts = [o.object_id for o in pl.objects
             if o.room_id == pl.room_id and o.support_id is None and o.kind in CLUTTER_HOSTS]
    if hosts:
        pl.on_top(int(pl.rng.choice(hosts)), kind)


def dining_room_fitted(pl: RoomPlacer) -> None:
    """The small world's dining room, its table no longer than the room leaves room for
    (chairs and a walkway at both ends)."""
    long_m = max(pl.x1 - pl.x0, pl.y1 - pl.y0)
    if chance(pl, 0.95):
        center = ((pl.x0 + pl.x1) / 2, (pl.y0 + pl.y1) / 2)
        if dining_set(pl, center, float(np.clip(long_m - 1.8, 1.2, 2.0))) is None:
            dining_set(pl, center, 1.2)  # the doors leave less room: a smaller table
    if chance(pl, 0.35):
        pl.in_corner("potted_plant")
    if chance(pl, 0.4):
        cab = pl.against_wall("cabinet")
        if cab is not None:
            pl.maybe_on_top(cab, {"vase": 0.4, "clock": 0.3, "bottle": 0.3, "book": 0.2}, 2)
    if chance(pl, 0.2):
        pl.on_wall("wall_clock", float(pl.rng.uniform(1.7, 2.0)))


def family_room(pl: RoomPlacer) -> None:
    couch = _couch_facing_tv(pl, 0.35, 0.35, 0.5)
    if couch is not None and chance(pl, 0.5):
        coffee_table(pl, couch, {"book": 0.3, "cup": 0.3, "vase": 0.2})
    if chance(pl, 0.04):
        pl.against_wall("armchair")
    if chance(pl, 0.5):
        shelf(pl)
    if chance(pl, 0.12):
        pl.in_corner("potted_plant")
    if chance(pl, 0.25):
        st = pl.against_wall("side_table")
        if st is not None:
            pl.maybe_on_top(st, {"vase": 0.3, "clock": 0.2, "book": 0.3}, 1)


def bedroom(pl: RoomPlacer) -> None:
    """A bed with nightstands, storage, rarely a desk, a plant or a screen."""
    bed_with_nightstands(pl, {"book": 0.35, "clock": 0.3, "cup": 0.15, "bottle": 0.1})
    if chance(pl, 0.5):
        pl.against_wall("wardrobe")
    if chance(pl, 0.35):
        dr = pl.against_wall("dresser")
        if dr is not None:
            if chance(pl, 0.05):
                pl.on_top(dr, "tv")
            pl.maybe_on_top(dr, {"vase": 0.2, "book": 0.2, "clock": 0.15}, 1)
    if chance(pl, 0.06):
        desk_set(pl, 0.85, 0.1)
    if chance(pl, 0.04):
        pl.against_wall("armchair")
    if chance(pl, 0.03):
        pl.in_corner("potted_plant")


def toilet_room(pl: RoomPlacer) -> None:
    """A half bath: a toilet and, mostly, a small vanity with a sink."""
    if chance(pl, 0.97):
        pl.against_wall("toilet")
    if chance(pl, 0.8):
        van = pl.against_wall("vanity", size_m=(float(pl.rng.uniform(0.5, 0.7)), 0.42, 0.8))
        if van is not None:
            if chance(pl, 0.95):
                pl.on_top(van, "bathroom_sink")
            pl.maybe_on_top(van, {"bottle": 0.3, "small_plant": 0.1}, 1)


def closet(pl: RoomPlacer) -> None:
    """Shelves and a wardrobe along the walls, boxes, a few small things on the boards."""
    for p in (0.8, 0.4):
        if chance(pl, p):
            shelf(pl, items=SMALL_IN_STORAGE, most=2)
    if chance(pl, 0.3):
        pl.against_wall("wardrobe")
    if chance(pl, 0.3):
        pl.in_corner("storage_box")


def corridor(pl: RoomPlacer) -> None:
    if chance(pl, 0.15):
        cab = pl.against_wall("cabinet", size_m=(1.0, 0.35, 0.85))
        if cab is not None:
            pl.maybe_on_top(cab, {"vase": 0.4, "clock": 0.3, "book": 0.2}, 1)
    if chance(pl, 0.08):
        pl.on_wall("wall_clock", float(pl.rng.uniform(1.7, 2.0)))
    if chance(pl, 0.05):
        shelf(pl)


def laundry(pl: RoomPlacer) -> None:
    """Washer and dryer side by side, a counter with a utility sink, a cabinet, a shelf."""
    modules = ["washer", "dryer"] if chance(pl, 0.9) else []
    if chance(pl, 0.5):
        modules.append("counter")
    placed = run_along_walls(pl, modules)
    if "counter" in placed:
        if chance(pl, 0.6):
            pl.on_top(placed["counter"], "kitchen_sink")
        pl.maybe_on_top(placed["counter"], {"bottle": 0.6, "cup": 0.1}, 3)
    if chance(pl, 0.4):
        cab = pl.against_wall("cabinet")
        if cab is not None:
            pl.maybe_on_top(cab, {"bottle": 0.4}, 2)
    if chance(pl, 0.3):
        shelf(pl, items={"bottle": 0.5, "book": 0.1}, most=2)


def entryway(pl: RoomPlacer) -> None:
    """A bench, a console with a vase or a clock, a coat wardrobe, sometimes a plant."""
    if chance(pl, 0.35):
        pl.against_wall("bench")
    if chance(pl, 0.5):
        cab = pl.against_wall("cabinet", size_m=(float(pl.rng.uniform(0.8, 1.2)), 0.35, 0.85))
        if cab is not None:
            pl.maybe_on_top(cab, {"vase": 0.4, "clock": 0.25, "small_plant": 0.2, "book": 0.1}, 1)
    if chance(pl, 0.2):
        pl.against_wall("wardrobe")
    if chance(pl, 0.3):
        pl.in_corner("potted_plant")
    if chance(pl, 0.15):
        pl.on_wall("wall_clock", float(pl.rng.uniform(1.7, 2.0)))


def utility_room(pl: RoomPlacer) -> None:
    """Storage: shelves with bottles and boxes, a cabinet."""
    if chance(pl, 0.8):
        shelf(pl, items={"bottle": 0.5, "book": 0.2}, most=2)
    for _ in range(int(pl.rng.integers(0, 3))):
        pl.in_corner("storage_box")
    if chance(pl, 0.4):
        pl.against_wall("cabinet")


def garage(pl: RoomPlacer) -> None:
    """Storage along the walls, boxes in the corners, a workbench (a counter) with bottles;
    floor for a car, no target."""
    for p in (0.9, 0.5, 0.3):
        if chance(pl, p):
            shelf(pl, items={"bottle": 0.5, "book": 0.1, "cup": 0.1}, most=2)
    if chance(pl, 0.5):
        bench = pl.against_wall("counter", size_m=(float(pl.rng.uniform(1.2, 2.0)), 0.6, 0.9))
        if bench is not None:
            pl.maybe_on_top(bench, {"bottle": 0.5, "cup": 0.2}, 2)
    for _ in range(int(pl.rng.integers(0, 4))):
        pl.in_corner("storage_box")
    if chance(pl, 0.4):
        pl.against_wall("cabinet")


RECIPES = {
    "living_room": living_room, "kitchen": kitchen, "dining_room": dining_room_fitted, "bedroom": bedroom,
    "bathroom": bathroom, "office": partial(_office, plant_p=0.12, couch_p=None),  # rarely a plant, no couch
    "corridor": corridor, "family_room": family_room,
    "toilet": toilet_room, "closet": closet, "laundry": laundry, "entryway": entryway, "utility_room": utility_room,
    "garage": garage,
}


def furnish_rooms(
    room_types: list[str],
    rects_m: list[tuple[float, float, float, float]],
    keepouts: list[tuple[float, float, float, float]],
    rng: np.random.Generator,
    cfg: FurnishConfig,
) -> list[SceneObject]:
    """Objects of all rooms (room i: room_types[i] inside rects_m[i]), furnished in
    PRIORITY order (the bedrooms from the largest) under the house's caps."""
    unknown = sorted(set(room_types) - set(RECIPES))
    if unknown:
        raise ValueError(f"no Matterport3D-scale recipe for room types {unknown}; expected some of {sorted(RECIPES)}")
    eat_in = "dining_room" not in room_types  # the kitchen or living room then has the table
    recipes = {**RECIPES, "kitchen": partial(kitchen, eat_in=eat_in), "living_room": partial(living_room, eat_in=eat_in)}
    caps = dict(cfg.max_per_house)
    clutter_p = dict(cfg.clutter_by_room)
    area = [(x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in rects_m]
    order = sorted(range(len(room_types)), key=lambda i: (PRIORITY.index(room_types[i]), -area[i], i))
    objects: list[SceneObject] = []
    for i in order:
        pl = RoomPlacer(i, rects_m[i], keepouts, objects, rng, cfg.attempts, caps)
        recipes[room_types[i]](pl)
        if rng.random() < clutter_p.get(room_types[i], cfg.clutter_probability):
            clutter(pl)
    return objects
