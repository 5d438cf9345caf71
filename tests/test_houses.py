"""Procedural houses: determinism, splits, the house rules, and co-occurrence bounds."""

from __future__ import annotations

import numpy as np
import pytest

from datagen.categories import LABEL_NAMES, TARGET_CATEGORIES, semantic_index
from datagen.furniture import KINDS, surface_heights_m
from datagen.geodesic import distance_map, target_sources
from datagen.houses import SPLIT_SEEDS, HouseConfig, generate_house, generate_house_with_topdown, house, house_seed, split_of_seed
from datagen.layout import PlanConfig
from datagen.stats import cooccurrence_stats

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
    for (a0, a1), (b0, b1) in zip(ranges, ranges[1:]):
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
    with pytest.raises(ValueError, match="24 m"):
        PlanConfig(max_extent_m=30.0)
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
