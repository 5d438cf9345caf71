"""Procedural houses: determinism, splits, the house rules, and co-occurrence bounds."""

from __future__ import annotations

import numpy as np
import pytest

from datagen.world.categories import LABEL_NAMES, TARGET_CATEGORIES, semantic_index
from datagen.world.furniture import KINDS, surface_heights_m
from datagen.world.geodesic import distance_map, target_sources
from datagen.world.houses import (
    SPLIT_SEEDS,
    HouseConfig,
    generate_house,
    generate_house_with_topdown,
    house,
    house_seed,
    split_of_seed,
)
from datagen.world.layout import PlanConfig
from datagen.world.stats import cooccurrence_stats

N_STATS_HOUSES = 60  # `make stats` measures 200; 60 keeps the bounds meaningful and the test fast


@pytest.fixture(scope="module")
def houses():
    return [generate_house_with_topdown(house_seed("train", i)) for i in range(12)]


def test_same_seed_same_house_bit_for_bit():
    a, b = generate_house(7), generate_house(7)
    assert np.array_equal(a.mesh.vertices, b.mesh.vertices)
    assert np.array_equal(a.mesh.faces, b.mesh.faces)
    assert np.array_equal(a.face_labels, b.face_labels)
    assert a.objects == b.objects
    c = generate_house(8)
    assert len(c.mesh.vertices) != len(a.mesh.vertices) or not np.array_equal(c.mesh.vertices, a.mesh.vertices)


def test_splits_are_disjoint_seed_ranges():
    ranges = sorted(SPLIT_SEEDS.values())
    for (_a0, a1), (b0, _b1) in zip(ranges, ranges[1:]):
        assert a1 <= b0
    assert split_of_seed(house_seed("val", 3)) == "val"
    assert house("test", 0).meta["split"] == "test"
    with pytest.raises(ValueError, match="split"):
        house_seed("holdout", 0)
    with pytest.raises(ValueError, match="outside split 'val'"):
        house_seed("val", SPLIT_SEEDS["val"][1] - SPLIT_SEEDS["val"][0])


def test_house_rules(houses):
    for scene, td in houses:
        assert 4 <= len(scene.rooms) <= 10
        lo, hi = scene.bounds_m
        assert (hi[:2] - lo[:2]).max() <= 24.0
        assert 2.5 <= scene.meta["wall_height_m"] <= 3.0
        assert abs(lo[2] + 0.05) < 1e-9  # floor slab top at z = 0
        types = {r.room_type for r in scene.rooms}
        assert {"living_room", "kitchen", "bathroom", "bedroom"} <= types
        for d in scene.doors:
            if d.kind == "door":
                assert 0.8 - 1e-9 <= d.width_m <= 1.2 + 1e-9
            else:
                assert d.kind == "passage" and d.width_m >= 0.8
        present = {o.category for o in scene.objects} & set(TARGET_CATEGORIES)
        assert len(present) >= 3
        # one connected traversable piece that reaches every room
        import cv2

        n, _ = cv2.connectedComponents(td.traversable.astype(np.uint8), connectivity=8)
        assert n == 2
        assert set(np.unique(td.room_ids[td.traversable])) >= set(range(len(scene.rooms)))
        assert td.island_cells * td.grid.cell_size_m**2 <= HouseConfig().max_island_m2
        # every target category in the house can be walked to
        for target in present:
            dist = distance_map(target_sources(scene, td, target), td)
            assert np.isfinite(dist[td.traversable]).all(), target


def test_faces_carry_their_objects_category(houses):
    scene, _ = houses[0]
    for obj in scene.objects:
        faces = scene.face_objects == obj.object_id
        assert faces.any(), obj
        labels = set(scene.face_labels[faces].tolist())
        expected = "other" if obj.category is None else obj.category
        assert labels == {LABEL_NAMES.index(expected)}
    structure = scene.face_objects == -1
    assert set(np.unique(scene.face_labels[structure])) <= {LABEL_NAMES.index(n) for n in ("floor", "wall", "ceiling")}


def test_support_relations_are_physical(houses):
    n_supported = 0
    for scene, _ in houses:
        for obj in scene.objects:
            if obj.support_id is None:
                continue
            n_supported += 1
            sup = scene.objects[obj.support_id]
            assert KINDS[sup.kind].surfaces, f"{obj.kind} stands on {sup.kind}, which has no surface"
            assert min(abs(obj.position_m[2] - h) for h in surface_heights_m(sup)) < 1e-6
            # its centre is over the support's footprint
            assert sup.bbox_min_m[0] - 1e-6 <= obj.position_m[0] <= sup.bbox_max_m[0] + 1e-6
            assert sup.bbox_min_m[1] - 1e-6 <= obj.position_m[1] <= sup.bbox_max_m[1] + 1e-6
    assert n_supported > 20


def test_tvs_stand_on_furniture_or_hang_on_walls(houses):
    tvs = [(s, o) for s, _ in houses for o in s.objects if o.kind == "tv"]
    assert tvs
    for scene, tv in tvs:
        if tv.support_id is None:
            assert tv.position_m[2] >= 0.7  # wall-mounted
        else:
            assert scene.objects[tv.support_id].kind in ("tv_stand", "dresser")


def test_plan_config_rejects_contradictions():
    with pytest.raises(ValueError, match="min_rooms"):
        PlanConfig(min_rooms=6, max_rooms=5)
    with pytest.raises(ValueError, match="max_extent_m must be a finite number > 0"):
        PlanConfig(max_extent_m=0.0)
    # the house must fit its world's global map: 30 m does not fit the small world's 24 m
    with pytest.raises(ValueError, match=r"plan.max_extent_m 30.0 m does not fit the 24 m global map \(global_map_cells 480\)"):
        HouseConfig(plan=PlanConfig(max_extent_m=30.0))
    # 30 m fits 48 m centred on the house, not from every start
    wide = HouseConfig(plan=PlanConfig(max_extent_m=30.0), global_map_cells=960)
    assert wide.plan.max_extent_m == 30.0 and not wide.map_holds_house_from_any_start
    assert HouseConfig(plan=PlanConfig(max_extent_m=24.0), global_map_cells=960).map_holds_house_from_any_start
    with pytest.raises(ValueError, match="global_map_cells must be an int"):
        HouseConfig(global_map_cells=True)
    with pytest.raises(ValueError, match="door_height_m"):
        PlanConfig(door_height_m=(2.4, 2.6), wall_height_m=(2.5, 3.0))
    with pytest.raises(ValueError, match="min_targets"):
        HouseConfig(min_targets=7)


def test_cooccurrence_tendencies_within_bounds():
    """Tendencies, not rules: each share is strong but not 1 where the recipes leave room
    for exceptions. Measured over 200 train houses by `make stats` (README)."""
    scenes = [generate_house(house_seed("train", i)) for i in range(N_STATS_HOUSES)]
    s = cooccurrence_stats(scenes)
    bounds = {
        "chairs_within_1.5m_of_table_or_desk": (0.6, 0.95),
        "toilets_within_2m_of_sink": (0.75, 1.0),
        "televisions_in_room_with_couch": (0.4, 0.95),
        "beds_with_nightstand": (0.5, 0.95),
        "couches_in_living_room": (0.85, 1.0),
        "kitchens_with_oven_sink_refrigerator": (0.5, 0.95),
        "small_objects_on_furniture": (0.85, 1.0),
        "mean_targets_present": (4.0, 6.0),
    }
    for key, (lo, hi) in bounds.items():
        assert lo <= s[key] <= hi, f"{key} = {s[key]:.3f} outside [{lo}, {hi}]"
    assert s["mean_rooms"] >= 5.0
    # every target category occurs, none in every house
    for t in TARGET_CATEGORIES:
        share = s[f"houses_with_{t.replace(' ', '_')}"]
        assert 0.3 <= share <= 1.0, (t, share)
    assert semantic_index("chair") == 0


def test_adjacency_lift_against_a_hand_count():
    """Two toy houses: openings kitchen-dining x2, kitchen-bedroom, bedroom-bedroom (one
    more opening has an unknown room, as in scans, and does not count). Ends: kitchen 3,
    dining 2, bedroom 3 of 8; N = 4. Lift kitchen-dining = 2 / (4 * 3/8 * 2/8 * 2) = 2.667,
    kitchen-bedroom = 1 / (4 * 3/8 * 3/8 * 2) = 0.889, bedroom-bedroom = 1 / (4 * 3/8 * 3/8) = 1.778."""
    from types import SimpleNamespace as NS

    from datagen.world.stats import adjacency_lift

    def toy(types, joins):
        rooms = [NS(room_id=i, room_type=t) for i, t in enumerate(types)]
        return NS(rooms=rooms, doors=[NS(room_ids=j) for j in joins])

    scenes = [toy(["kitchen", "dining_room", "bedroom"], [(0, 1), (2, 0), (1, -1)]),
              toy(["dining_room", "kitchen", "bedroom", "bedroom"], [(1, 0), (2, 3)])]
    lift = adjacency_lift(scenes)
    assert set(lift) == {"dining_room-kitchen", "bedroom-kitchen", "bedroom-bedroom"}
    assert lift["dining_room-kitchen"]["openings"] == 2
    assert lift["dining_room-kitchen"]["lift"] == pytest.approx(2 / (4 * 3 / 8 * 2 / 8 * 2))
    assert lift["bedroom-kitchen"]["lift"] == pytest.approx(1 / (4 * 3 / 8 * 3 / 8 * 2))
    assert lift["bedroom-bedroom"]["lift"] == pytest.approx(1 / (4 * 3 / 8 * 3 / 8))
    # the expected counts of all type pairs (observed or not) sum to N
    e = {"kitchen": 3 / 8, "dining_room": 2 / 8, "bedroom": 3 / 8}
    names = sorted(e)
    assert sum(4 * e[a] * e[b] * (1 if a == b else 2) for i, a in enumerate(names) for b in names[i:]) == pytest.approx(4.0)


@pytest.mark.parametrize("seed", range(6))
def test_zoned_order_keeps_the_rooms_and_groups_them_by_zone(seed):
    from datagen.world.layout import PUBLIC_ROOMS, room_programme, zoned_order

    rng = np.random.default_rng(seed)
    types = room_programme(int(rng.integers(4, 11)), False, rng)
    order = zoned_order(types, rng)
    assert sorted(order) == sorted(types)
    public = [i for i, t in enumerate(order) if t in PUBLIC_ROOMS]
    assert public == list(range(public[0], public[0] + len(public)))  # one run, at an end
    assert public[0] == 0 or public[-1] == len(order) - 1
    run = [order[i] for i in public]
    assert run in ([t for t in PUBLIC_ROOMS if t in types], [t for t in reversed(PUBLIC_ROOMS) if t in types])
    for i, t in enumerate(order):  # a bathroom follows a bedroom while there are bedrooms for it
        if t == "bathroom" and order[:i].count("bathroom") < types.count("bedroom"):
            assert "bedroom" in order[max(0, i - 2):i]


def test_zoned_plans_join_the_public_rooms_and_keep_bedrooms_from_the_kitchen():
    """The zoning option (the default world has none: rooms in random order) measured on
    60 houses: kitchens, dining and living rooms joined far more often than chance,
    bedrooms and kitchens less; without it the lifts stay near 1 (make stats, README)."""
    from datagen.world.houses import HouseConfig
    from datagen.world.layout import PlanConfig
    from datagen.world.stats import adjacency_lift

    zoned = adjacency_lift([generate_house(house_seed("train", i), HouseConfig(plan=PlanConfig(zoning=1.0)))
                            for i in range(N_STATS_HOUSES)])
    plain = adjacency_lift([generate_house(house_seed("train", i)) for i in range(N_STATS_HOUSES)])
    assert zoned["kitchen-living_room"]["lift"] > 2.0 and zoned["dining_room-living_room"]["lift"] > 1.5
    assert zoned["bedroom-kitchen"]["lift"] < 0.7
    assert plain["kitchen-living_room"]["lift"] < zoned["kitchen-living_room"]["lift"] - 0.5
    assert plain["bedroom-kitchen"]["lift"] > zoned["bedroom-kitchen"]["lift"] + 0.15


@pytest.mark.parametrize("bad", [-0.1, 1.5])
def test_zoning_must_be_a_probability(bad):
    from datagen.world.layout import PlanConfig

    with pytest.raises(ValueError, match="zoning"):
        PlanConfig(zoning=bad)
