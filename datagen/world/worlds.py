"""The named worlds: one HouseConfig per preset of the procedural generator.

    generate_house_with_topdown(seed, world_config("mp3d"))

`mp3d`, the default world (DEFAULT_WORLD: every job's houses unless told otherwise; the
evaluator's default export, data/exports/mp3d, was trained on it), is the
Matterport3D-scale world of DESIGN.md section 4: one floor of 8-25 rooms (corridors
included) of the kinds Matterport3D labels, laid out by zone inside a
rectangular, L-, U- or T-shaped outline of at most 23 m a side (datagen/world/zoning.py),
furnished with densities per room type and at most a few instances of each target per
house (datagen/world/furnish_mp3d.py), and an agent's global map of 48 m (the small
world's is the paper's 24 m). A world's name is recorded wherever houses are made
from it (stores, evaluation runs, and the meta of every house but the small world's), so
that two runs on different worlds never mix. `small` is the world of 4-10 rooms (about
12 x 8 m) that the project started with; it stays, named, for the tests, the demo and the
small-world configs (each says `world: small`). Evaluation records written before worlds
had names (no `world` in their settings) are small-world runs (PRE_WORLD_RECORDS).
"""

from __future__ import annotations

from dataclasses import replace

from datagen.world.furnish import FurnishConfig
from datagen.world.houses import HouseConfig
from datagen.world.layout import PlanConfig
from datagen.world.outline import OutlineConfig

MP3D = HouseConfig(
    name="mp3d",
    plan=PlanConfig(
        min_rooms=8,
        max_rooms=25,
        max_extent_m=23.0,
        corridor_width_m=(1.3, 1.7),
        extra_opening_probability=0.25,  # between public rooms and corridors only: loops
        door_width_m=(0.8, 1.0),  # interior doors: a narrow view into the next room
        passage_probability=0.1,  # open-plan neighbours: mostly doors, so that a room hides the next
    ),
    outline=OutlineConfig(room_count_draws=3),  # room counts lean to the large end of 8-25
    furnish=FurnishConfig(
        recipes="mp3d",
        door_clearance_m=0.6,  # rooms with three or four openings still take a dining table
        clutter_probability=0.15,
        clutter_by_room=(
            ("living_room", 0.3), ("family_room", 0.3), ("kitchen", 0.25), ("dining_room", 0.2), ("office", 0.3),
            ("bedroom", 0.2), ("bathroom", 0.1), ("toilet", 0.05), ("closet", 0.1), ("corridor", 0.05),
            ("laundry", 0.15), ("entryway", 0.1), ("utility_room", 0.2),
            ("garage", 0.2),
        ),
        max_per_house=(("tv", 1), ("couch", 1), ("potted plant", 1), ("bed", 4), ("toilet", 3)),
    ),
    plan_tries=10,
    # The agent starts at the centre of its global map, so the map must reach the house's
    # full extent in every direction from any start: twice the largest side. 960 cells
    # (48 m) hold a 23 m house from any start; the paper's 480 (24 m, the small world's,
    # whose houses are at most 16.2 m long on the test split) would cut off 14 % of an
    # mp3d house's floor from a random start, up to 67 %. The planner's cost does not grow
    # with the map: its fields are cropped to the explored area (datagen/explore/planner.py).
    global_map_cells=960,
)

# Worlds for generalisation (issue 20): houses a model trained on `mp3d` has not seen.
# `mp3d_unzoned`: the same programmes and outlines, the room types dealt to the rooms at
# random (no zoning: a kitchen as likely beside a bedroom as beside the dining room).
MP3D_UNZONED = replace(MP3D, name="mp3d_unzoned", outline=replace(MP3D.outline, shuffle_room_types=1.0))
# `mp3d_large`: 20-32 rooms up to 28 m a side (mp3d: 8-25, 23 m), in a 60 m agent map.
MP3D_LARGE = replace(MP3D, name="mp3d_large", plan=replace(MP3D.plan, min_rooms=20, max_rooms=32, max_extent_m=28.0),
                     global_map_cells=1200)

WORLDS: dict[str, HouseConfig] = {
    "small": HouseConfig(),
    "mp3d": MP3D,
    "mp3d_unzoned": MP3D_UNZONED,
    "mp3d_large": MP3D_LARGE,
}
DEFAULT_WORLD = "mp3d"
PRE_WORLD_RECORDS = "small"  # the world of records and episode lists that predate the `world` setting


def unknown_world(name: str, flag: str = "") -> str:
    """The one message for a world name not in WORLDS, naming the known ones (and the
    option that gave it, when `flag` is given)."""
    return f"unknown world {name!r}{f' ({flag})' if flag else ''}; expected one of {list(WORLDS)}"


def world_config(name: str) -> HouseConfig:
    """The HouseConfig of a named world; a clear error naming the known ones."""
    if name not in WORLDS:
        raise ValueError(unknown_world(name))
    return WORLDS[name]


def global_map_cells(name: str) -> int:
    """The side of the agent's global map in world `name` (HouseConfig.global_map_cells)."""
    return world_config(name).global_map_cells


for _name, _cfg in WORLDS.items():  # a world's config carries its own name
    if _cfg.name != _name:
        raise RuntimeError(f"WORLDS[{_name!r}] is a HouseConfig named {_cfg.name!r}")
