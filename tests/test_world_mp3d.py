"""The Matterport3D-scale world (`mp3d` preset): valid houses, outlines, zoning, counts,
and the small world left exactly as it was."""

from __future__ import annotations

import hashlib
import json
from collections import Counter, defaultdict

import cv2
import numpy as np
import pytest

from datagen.explore.mapper import MapperConfig, SemanticMapper
from datagen.world.camera import Pose
from datagen.world.categories import TARGET_CATEGORIES
from datagen.world.corridor_block import max_aspect, min_side
from datagen.world.furnish import FurnishConfig
from datagen.world.furnish_mp3d import RECIPES, furnish_rooms
from datagen.world.guillotine import split_rooms
from datagen.world.houses import (
    HouseConfig,
    assemble,
    check_house,
    furnish,
    generate_house,
    generate_house_with_topdown,
    house_seed,
)
from datagen.world.layout import make_plan
from datagen.world.outline import OUTLINE_KINDS, OutlineConfig
from datagen.world.placement import RoomPlacer
from datagen.world.programme import MAX_BEDROOMS, MAX_TOILETS, room_counts
from datagen.world.worlds import DEFAULT_WORLD, WORLDS, global_map_cells, world_config
from datagen.world.zoning import make_zoned_plan

MP3D = world_config("mp3d")
N_HOUSES = 10
N_PLANS = 80  # plans alone are cheap (a few ms): the zoning tendencies are measured on these
MP3D_ROOM_TYPES = {"living_room", "family_room", "kitchen", "dining_room", "bedroom", "bathroom", "toilet", "closet",
                   "corridor", "office", "laundry", "entryway", "utility_room", "garage"}


def _scene_hash(scene, meta: bool = True) -> str:
    d = hashlib.sha256()
    for a in (scene.mesh.vertices, scene.mesh.faces, scene.face_labels, scene.face_objects):
        d.update(np.ascontiguousarray(a).tobytes())
    d.update(repr([(o.kind, o.room_id, o.position_m, o.yaw_deg, o.size_m, o.support_id) for o in scene.objects]).encode())
    d.update(repr([(r.room_type, np.round(r.polygon_xy_m, 9).tolist()) for r in scene.rooms]).encode())
    d.update(repr([(x.kind, x.room_ids, x.center_xy_m, x.width_m) for x in scene.doors]).encode())
    if meta:
        d.update(json.dumps(scene.meta, sort_keys=True).encode())
    return d.hexdigest()[:16]


# Measured before the mp3d world was added (commit c519d67): the small world's plan, furniture
# and mesh per seed (no top-down check involved), and whole houses (check and meta included).
SMALL_GENERATOR_HASHES = {
    0: "3674d7272dda38ce", 1: "b12e2b7a6b471602", 2: "c468db17ce228d84", 3: "283320e2b86978bd", 5: "3805c0d9f3d24475",
    8: "6ff6d1cf1beb1053", 13: "5baee68574c7af9a", 21: "32bf52381da0bf71", 34: "e84ef85cad4901e2",
}
# Whole houses, remeasured after the rasteriser's cell-boundary fix, which bumped the meta's
# generator_version to "2" and leaves these seeds' houses as they were (it changes about 1 % of
# small seeds, through which furnishing passes check_house).
# Remeasured when generator_version became "3" (the mp3d world's garages and halls): only
# the meta's version changed; SMALL_GEOMETRY_HASHES, the same houses without their meta,
# are those of version "2".
SMALL_HOUSE_HASHES = {1: "ef52c2cfa66de204", 2: "3ab6ddd9240db436", 3: "acd36d33071da935", 1_000_000: "2b2160834a471774"}
SMALL_GEOMETRY_HASHES = {1: "b12e2b7a6b471602", 2: "c468db17ce228d84", 3: "283320e2b86978bd", 1_000_000: "158821de34dde142"}


def test_small_world_generator_is_unchanged():
    cfg = world_config("small")
    assert cfg == HouseConfig() and DEFAULT_WORLD == "mp3d"
    for seed, expected in SMALL_GENERATOR_HASHES.items():
        rng = np.random.default_rng(seed)
        plan = make_plan(rng, cfg.plan)
        assert plan.outline_kind is None and plan.outline_rects is None
        assert _scene_hash(assemble("x", plan, furnish(plan, rng, cfg.furnish), {}), meta=False) == expected, seed


def test_small_houses_are_unchanged_and_record_no_world():
    for seed, expected in SMALL_HOUSE_HASHES.items():
        scene = generate_house(seed, world_config("small"))
        assert not {"world", "outline", "room_types"} & set(scene.meta)
        assert _scene_hash(scene) == expected, seed
        assert _scene_hash(scene, meta=False) == SMALL_GEOMETRY_HASHES[seed], seed


@pytest.fixture(scope="module")
def houses():
    return [generate_house_with_topdown(house_seed("train", i), MP3D) for i in range(N_HOUSES)]


@pytest.fixture(scope="module")
def plans():
    return [make_zoned_plan(np.random.default_rng(seed), MP3D.plan, MP3D.outline) for seed in range(N_PLANS)]


def test_mp3d_houses_are_valid(houses):
    for scene, td in houses:
        assert check_house(scene, td, MP3D) is None
        n, _ = cv2.connectedComponents(td.traversable.astype(np.uint8), connectivity=8)
        assert n == 2  # one connected floor
        assert set(np.unique(td.room_ids[td.traversable])) >= set(range(len(scene.rooms)))
        present = {o.category for o in scene.objects} & set(TARGET_CATEGORIES)
        assert len(present) >= MP3D.min_targets


def test_mp3d_houses_are_deterministic():
    a = generate_house(house_seed("val", 3), MP3D)
    b = generate_house(house_seed("val", 3), MP3D)
    assert _scene_hash(a) == _scene_hash(b)
    assert _scene_hash(generate_house(house_seed("val", 4), MP3D)) != _scene_hash(a)


def test_mp3d_meta_sizes_and_room_types(houses):
    for scene, _ in houses:
        meta = scene.meta
        assert meta["world"] == "mp3d" and meta["outline"] in OUTLINE_KINDS
        assert meta["room_types"] == [r.room_type for r in scene.rooms]
        assert len(meta["room_zones"]) == len(scene.rooms)
        assert set(meta["room_types"]) <= MP3D_ROOM_TYPES
        assert MP3D.plan.min_rooms <= len(scene.rooms) <= MP3D.plan.max_rooms
        assert max(meta["size_m"]) <= MP3D.plan.max_extent_m + 1e-6
        lo, hi = scene.bounds_m
        assert (hi[:2] - lo[:2]).max() <= MP3D.plan.max_extent_m + 0.13  # walls: half a thickness each side
        assert {"living_room", "kitchen", "bedroom", "bathroom"} <= set(meta["room_types"])
    assert np.mean([len(s.rooms) for s, _ in houses]) >= 12
    assert max(max(s.meta["size_m"]) for s, _ in houses) >= 17.0  # larger than the small world's 16 m


def test_outlines_cover_the_rooms_and_carry_the_floor(plans, houses):
    kinds = Counter(p.outline_kind for p in plans)
    assert set(kinds) == set(OUTLINE_KINDS)  # all four kinds occur
    assert all(n >= 0.08 * len(plans) for n in kinds.values()), kinds
    parts = {"rect": 1, "L": 2, "T": 2, "U": 3}
    for p in plans:
        assert len(p.outline_rects) == parts[p.outline_kind]
        outline_m2 = sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in p.outline_rects)
        assert sum(r.width * r.depth for r in p.rooms) == pytest.approx(outline_m2, rel=1e-6)
        for r in p.rooms:  # every room inside one part of the outline
            assert any(r.x0 >= x0 - 1e-6 and r.y0 >= y0 - 1e-6 and r.x1 <= x1 + 1e-6 and r.y1 <= y1 + 1e-6
                       for x0, y0, x1, y1 in p.outline_rects)
    for scene, td in houses:  # no floor outside the rooms (an L's missing corner is not walkable)
        if scene.meta["outline"] == "rect":
            continue
        inside = np.zeros(td.grid.shape, dtype=bool)
        for r in scene.rooms:
            rr, cc = td.grid.cell_index(r.polygon_xy_m)
            inside[rr.min():rr.max() + 1, cc.min():cc.max() + 1] = True
        grown = cv2.dilate(inside.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)  # walls
        assert not (td.floor & ~grown).any()


def _neighbours(plan) -> dict[int, set[str]]:
    nb = defaultdict(set)
    for o in plan.openings:
        a, b = o.rooms
        nb[a].add(plan.rooms[b].room_type)
        nb[b].add(plan.rooms[a].room_type)
    return nb


def test_zoning_tendencies(plans):
    n = Counter()
    for p in plans:
        nb = _neighbours(p)
        n["loops"] += len(p.openings) > len(p.rooms) - 1
        for i, r in enumerate(p.rooms):
            t = r.room_type
            n[t] += 1
            if t == "bathroom":
                n["bath_ok"] += bool(nb[i] & {"bedroom", "corridor"})
            elif t == "dining_room":
                n["dining_kitchen"] += "kitchen" in nb[i]
            elif t == "bedroom":
                n["bedroom_public"] += bool(nb[i] & {"kitchen", "dining_room"})
                n["bedroom_corridor"] += "corridor" in nb[i]
            elif t == "closet":
                n["closet_ok"] += bool(nb[i] & {"bedroom", "corridor", "entryway"})
            elif t == "corridor":  # a dead end: on no loop (removing any of its openings cuts the plan)
                n["dead_end"] += all(_cuts(p, k) for k, o in enumerate(p.openings) if i in o.rooms)
        n["public_together"] += _public_rooms_connected(p)
    assert n["bath_ok"] >= 0.95 * n["bathroom"]  # bathrooms open onto a bedroom or a corridor
    assert n["dining_kitchen"] >= 0.75 * n["dining_room"]  # dining next to the kitchen, mostly
    assert n["bedroom_public"] <= 0.05 * n["bedroom"]  # bedrooms away from kitchen and dining room
    assert n["bedroom_corridor"] >= 0.7 * n["bedroom"]
    assert n["closet_ok"] >= 0.9 * n["closet"]  # closets open onto a bedroom, a corridor or the entry
    assert n["corridor"] >= len(plans) and n["dead_end"] >= 0.2 * n["corridor"]  # several corridors, dead ends
    assert n["loops"] >= 0.3 * len(plans)  # ... and loops
    assert n["public_together"] >= 0.9 * len(plans)


def _cuts(plan, k: int) -> bool:
    """Whether the plan falls apart without opening k."""
    links = defaultdict(set)
    for m, o in enumerate(plan.openings):
        if m != k:
            links[o.rooms[0]].add(o.rooms[1])
            links[o.rooms[1]].add(o.rooms[0])
    seen, todo = {0}, [0]
    while todo:
        for j in links[todo.pop()] - seen:
            seen.add(j)
            todo.append(j)
    return len(seen) < len(plan.rooms)


def _public_rooms_connected(plan) -> bool:
    """Living room, dining room and kitchen reach each other without leaving the public zone."""
    public = {i for i, r in enumerate(plan.rooms) if r.room_type in ("living_room", "dining_room", "kitchen")}
    open_zone = {i for i, r in enumerate(plan.rooms) if r.zone in ("pub", "svc") or i in public}
    seen, todo = set(), [min(public)]
    while todo:
        i = todo.pop()
        seen.add(i)
        for o in plan.openings:
            if i in o.rooms:
                j = o.rooms[1] if o.rooms[0] == i else o.rooms[0]
                if j in open_zone and j not in seen:
                    todo.append(j)
    return public <= seen


def test_instance_counts_follow_real_homes(houses):
    counts = {t: [len(s.objects_of(t)) for s, _ in houses] for t in TARGET_CATEGORIES}
    caps = dict(MP3D.furnish.max_per_house)
    for t, most in caps.items():
        assert max(counts[t]) <= most, t
    assert 1 <= min(counts["toilet"]) and max(counts["toilet"]) <= 3 and np.mean(counts["toilet"]) <= 2.6
    assert 1 <= min(counts["bed"]) and max(counts["bed"]) <= 4
    # one living area: one tv, one couch, one plant cluster (at most), in most houses a couch
    assert max(counts["tv"]) <= 1 and max(counts["couch"]) <= 1 and max(counts["potted plant"]) <= 1
    assert np.mean(counts["couch"]) >= 0.6 and np.mean(counts["tv"]) >= 0.5
    # chairs at dining tables and desks, in the dining room, the office or an eat-in kitchen
    chairs = [(s, c) for s, _ in houses for c in s.objects_of("chair")]
    near = sum(any(o.kind in ("dining_table", "desk") and o.room_id == c.room_id for o in s.objects)
               for s, c in chairs if c.kind == "chair")
    assert near >= 0.9 * sum(c.kind == "chair" for _, c in chairs)
    rooms = Counter(s.rooms[c.room_id].room_type for s, c in chairs)
    assert rooms["dining_room"] + rooms["office"] + rooms["kitchen"] + rooms["living_room"] >= 0.9 * len(chairs), rooms
    for s, _ in houses:  # the kitchen and living room seat the house only without a dining room
        if "dining_room" in s.meta["room_types"]:
            assert not any(s.rooms[c.room_id].room_type in ("kitchen", "living_room")
                           for c in s.objects_of("chair") if c.kind == "chair")
    for seed in range(50):  # a larger house brings closets and service rooms, not bedrooms and bathrooms
        c = room_counts(25, np.random.default_rng(seed))
        assert c["bedroom"] <= MAX_BEDROOMS and c["bathroom"] + c.get("toilet", 0) <= MAX_TOILETS
        assert c["kitchen"] == c["living_room"] == 1 and sum(c.values()) == 25


def test_a_house_without_a_dining_room_eats_in_the_kitchen():
    rect, keep = [(0.0, 0.0, 4.5, 4.0)], []
    alone = [furnish_rooms(["kitchen"], rect, keep, np.random.default_rng(seed), MP3D.furnish) for seed in range(12)]
    assert sum(o.kind == "dining_table" for objs in alone for o in objs) >= 3  # eat-in: table and chairs
    assert sum(o.kind == "chair" for objs in alone for o in objs) >= 6
    with_dining = sum(o.kind == "dining_table" and o.room_id == 0 for seed in range(12) for o in furnish_rooms(
        ["kitchen", "dining_room"], [rect[0], (5.0, 0.0, 9.0, 4.0)], keep, np.random.default_rng(seed), MP3D.furnish))
    assert with_dining == 0  # the dining room has the table


def test_caps_are_shared_by_the_rooms_of_a_house():
    objects = []
    caps = {"tv": 1}
    rng = np.random.default_rng(0)
    a = RoomPlacer(0, (0.0, 0.0, 4.0, 4.0), [], objects, rng, caps=caps)
    b = RoomPlacer(1, (5.0, 0.0, 9.0, 4.0), [], objects, rng, caps=caps)
    assert a.on_wall("tv", 1.0) is not None
    assert caps == {"tv": 0} and not b.allows("tv") and b.allows("chair")
    assert b.on_wall("tv", 1.0) is None and b.against_wall("tv_stand") is not None
    with pytest.raises(RuntimeError, match="'tv'"):
        b.add("tv", (6.0, 1.0, 1.0), 0.0, (1.0, 0.05, 0.6))


def test_guillotine_keeps_order_and_sides():
    rng = np.random.default_rng(3)
    areas = [6.0, 2.6, 24.0, 13.0, 14.0, 5.5]
    mins = [1.6, 1.2, 3.2, 3.0, 2.4, 1.6]
    rects = split_rooms(areas, (0.0, 0.0, 9.0, 7.2), mins, [3.2, 3.0, 2.8, 2.8, 2.8, 3.2], rng)
    assert rects is not None and len(rects) == len(areas)
    assert sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in rects) == pytest.approx(9.0 * 7.2)
    for (x0, y0, x1, y1), m in zip(rects, mins):
        assert min(x1 - x0, y1 - y0) >= m - 1e-9
    assert split_rooms([1.0, 50.0], (0.0, 0.0, 1.0, 51.0), [2.4, 2.4], [2.8, 2.8], rng) is None


def test_configs_reject_contradictions():
    assert set(WORLDS) >= {"small", "mp3d"} and all(cfg.name == name for name, cfg in WORLDS.items())
    with pytest.raises(ValueError, match="unknown world 'big'"):
        world_config("big")
    with pytest.raises(ValueError, match="shape_weights"):
        OutlineConfig(shape_weights=(("O", 1.0),))
    with pytest.raises(ValueError, match="wing_depth_m"):
        OutlineConfig(wing_depth_m=(8.0, 5.0))
    with pytest.raises(ValueError, match="stack_probability"):
        OutlineConfig(stack_probability=1.5)
    with pytest.raises(ValueError, match="room_count_draws"):
        OutlineConfig(room_count_draws=0)
    with pytest.raises(ValueError, match="recipes"):
        FurnishConfig(recipes="castle")
    with pytest.raises(ValueError, match="'sofa'"):
        FurnishConfig(max_per_house=(("sofa", 2),))
    with pytest.raises(ValueError, match="name"):
        HouseConfig(name="")
    assert set(RECIPES) == MP3D_ROOM_TYPES


def test_the_global_map_holds_the_whole_house_from_any_start(houses):
    """From the traversable cells farthest out in each direction, a mapper of the world's
    global map size (HouseConfig.global_map_cells) holds every floor cell of the house."""
    assert global_map_cells("small") == MapperConfig().global_size_cells == 480 and global_map_cells("mp3d") == 960
    assert MP3D.map_holds_house_from_any_start and world_config("mp3d_large").map_holds_house_from_any_start
    assert not world_config("small").map_holds_house_from_any_start  # the paper's 24 m: central starts only
    mapper = SemanticMapper(MapperConfig(global_size_cells=global_map_cells("mp3d")))
    small = SemanticMapper(MapperConfig())
    outside_small = 0
    for _, td in houses:
        rc = np.argwhere(td.floor)
        xy = np.array([td.grid.cell_center_m(r, c) for r, c in rc[[rc[:, 0].argmin(), rc[:, 0].argmax(), rc[:, 1].argmin(), rc[:, 1].argmax()]]])
        free = np.argwhere(td.traversable)
        starts = free[[free[:, 0].argmin(), free[:, 0].argmax(), free[:, 1].argmin(), free[:, 1].argmax()]]
        for r, c in starts:
            x, y = td.grid.cell_center_m(r, c)
            for m in (mapper, small):
                m.reset(Pose(float(x), float(y), 0.0))
            assert all(mapper.in_global_map(Pose(float(px), float(py), 0.0)) for px, py in xy)
            outside_small += not all(small.in_global_map(Pose(float(px), float(py), 0.0)) for px, py in xy)
    assert outside_small > 0  # the paper's 24 m map would not do: the test has teeth
    with pytest.raises(ValueError, match="unknown world"):
        global_map_cells("nowhere")


def _adjacent_share(plans, a: str, b: str) -> float:
    """Of the rooms of type a, the share with an opening onto a room of type b."""
    n = hit = 0
    for p in plans:
        nb = _neighbours(p)
        for i, r in enumerate(p.rooms):
            if r.room_type == a:
                n += 1
                hit += b in nb[i]
    return hit / max(n, 1)


def test_the_unzoned_world_deals_room_types_at_random(plans):
    """mp3d_unzoned: the mp3d programmes and outlines with the room types dealt to the rooms
    at random (OutlineConfig.shuffle_room_types): every room still fits its type, no suite
    is left, and the zoned adjacencies fall to chance."""
    cfg = world_config("mp3d_unzoned")
    assert cfg.outline.shuffle_room_types == 1.0 and cfg.plan == MP3D.plan
    unzoned = [make_zoned_plan(np.random.default_rng(seed), cfg.plan, cfg.outline) for seed in range(40)]
    for p in unzoned:
        assert all(r.suite == -1 and r.zone == "" for r in p.rooms)  # an unzoned plan's meta
        for r in p.rooms:
            short, long = sorted((r.width, r.depth))
            assert short >= min_side(r.room_type) - 1e-9 and long / short <= max_aspect(r.room_type) + 1e-9
        assert {"living_room", "kitchen", "bedroom", "bathroom"} <= {r.room_type for r in p.rooms}
    assert _adjacent_share(plans, "dining_room", "kitchen") >= 0.75
    assert _adjacent_share(unzoned, "dining_room", "kitchen") < 0.4
    assert _adjacent_share(plans, "living_room", "entryway") > 2 * _adjacent_share(unzoned, "living_room", "entryway")
    # the option draws nothing when off: mp3d's plans are those of a config without it
    seed_plan = make_zoned_plan(np.random.default_rng(5), MP3D.plan, MP3D.outline)
    assert [r.room_type for r in seed_plan.rooms] == [r.room_type for r in plans[5].rooms]


def test_the_large_world_has_more_rooms_and_its_map_holds_them():
    """mp3d_large: 20-32 rooms up to 28 m a side, in a 60 m agent map that holds the whole
    house from its farthest starts; a world whose house cannot fit its map is refused."""
    cfg = world_config("mp3d_large")
    assert cfg.global_map_cells == 1200 and cfg.plan.max_extent_m == 28.0
    mapper = SemanticMapper(MapperConfig(global_size_cells=cfg.global_map_cells))
    for i in range(2):
        scene, td = generate_house_with_topdown(house_seed("test", i), cfg)
        assert check_house(scene, td, cfg) is None
        assert 20 <= len(scene.rooms) <= 32 and max(scene.meta["size_m"]) <= 28.0 + 1e-6
        rc = np.argwhere(td.floor)
        corners = [td.grid.cell_center_m(r, c) for r, c in rc[[rc[:, 0].argmin(), rc[:, 0].argmax(), rc[:, 1].argmin(), rc[:, 1].argmax()]]]
        free = np.argwhere(td.traversable)
        for r, c in free[[free[:, 0].argmin(), free[:, 0].argmax(), free[:, 1].argmin(), free[:, 1].argmax()]]:
            mapper.reset(Pose(*map(float, td.grid.cell_center_m(r, c)), 0.0))
            assert all(mapper.in_global_map(Pose(float(x), float(y), 0.0)) for x, y in corners)
    with pytest.raises(ValueError, match="does not fit the 24 m global map"):
        HouseConfig(plan=cfg.plan)
