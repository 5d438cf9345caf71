"""`distnav stats`: a world's house statistics (datagen/world/stats.py) against hand counts,
the outline kinds, the zoned adjacency pairs, the job on `small` and on a preset registered
for the test; and the episode statistics of a suite (navigator/eval/episode_stats.py)
against the episodes themselves and an independent look-around by the navigator."""

from __future__ import annotations

import json
from dataclasses import replace
from types import SimpleNamespace as NS

import numpy as np
import pytest

from datagen.world import worlds
from datagen.world.categories import SEMANTIC_CATEGORIES, TARGET_CATEGORIES, semantic_index
from datagen.world.geodesic import supports_of
from datagen.world.houses import HouseConfig, generate_house_with_topdown, house_seed
from datagen.world.layout import PlanConfig
from datagen.world.stats import (
    adjacency_lift,
    distribution,
    house_record,
    house_stats,
    outline_kind,
    rooms_outline_kind,
    zoned_lifts,
)
from datagen.world.stats import main as stats_main
from navigator import cli
from navigator.agent.config import NavigatorConfig
from navigator.agent.navigator import Navigator
from navigator.eval.episode_stats import episode_stats, euclidean_to_cells_m
from navigator.eval.episodes import SuiteConfig, findable, findable_distance_maps, load_house, make_episodes

SIX_TO_EIGHT = HouseConfig(plan=PlanConfig(min_rooms=6, max_rooms=8))


@pytest.fixture(scope="module")
def val_houses():
    return [generate_house_with_topdown(house_seed("val", i)) for i in range(3)]


def test_house_stats_against_a_hand_count(val_houses):
    recs = [house_record(s, td) for s, td in val_houses]
    st = house_stats(recs)
    rooms = [len(s.rooms) for s, _ in val_houses]
    assert st["houses"] == 3 and st["rooms_per_house"]["mean"] == pytest.approx(np.mean(rooms))
    assert st["rooms_per_house"]["min"] == min(rooms) and st["rooms_per_house"]["max"] == max(rooms)
    # the rooms are rectangles: width x depth of each polygon's corners
    def box_area(r):
        (x0, y0), (x1, y1) = r.polygon_xy_m.min(0), r.polygon_xy_m.max(0)
        return (x1 - x0) * (y1 - y0)
    areas = [sum(box_area(r) for r in s.rooms) for s, _ in val_houses]
    assert st["floor_area_m2_per_house"]["mean"] == pytest.approx(np.mean(areas))
    assert st["floor_area_m2_per_house"]["median"] == pytest.approx(np.median(areas))
    bedrooms = [box_area(r) for s, _ in val_houses for r in s.rooms if r.room_type == "bedroom"]
    assert st["room_types"]["bedroom"]["area_m2"]["n"] == len(bedrooms)
    assert st["room_types"]["bedroom"]["area_m2"]["mean"] == pytest.approx(np.mean(bedrooms))
    assert st["room_types"]["bedroom"]["rooms_per_house"] == pytest.approx(len(bedrooms) / 3)
    assert sum(v["floor_share"] for v in st["room_types"].values()) == pytest.approx(1.0)
    trav = [td.traversable.sum() * 0.05**2 for _, td in val_houses]
    assert st["traversable_m2_per_house"]["mean"] == pytest.approx(np.mean(trav))
    assert st["outline_kinds"] == {"rect": 1.0}  # the small world's plans partition a rectangle
    for c in ("chair", "bed", "book"):
        counts = [sum(o.category == c for o in s.objects) for s, _ in val_houses]
        assert st["objects_per_house"][c]["mean"] == pytest.approx(np.mean(counts))
        assert st["objects_per_house"][c]["max"] == max(counts)
        assert st["objects_per_house"][c]["houses_with"] == pytest.approx(np.mean([n > 0 for n in counts]))
    assert set(SEMANTIC_CATEGORIES) <= set(st["objects_per_house"])
    assert st["objects_per_house"]["all"]["mean"] == pytest.approx(np.mean([len(s.objects) for s, _ in val_houses]))


def test_distribution():
    d = distribution([1, 2, 3, 4, 10])
    assert d == {"n": 5, "mean": 4.0, "min": 1.0, "p10": pytest.approx(1.4), "median": 3.0, "p90": pytest.approx(7.6), "max": 10.0}
    assert distribution([]) == {"n": 0}


def rect(x0, y0, x1, y1, gap=0.06):
    """A room polygon, inset by half a wall as the plans' rooms are."""
    return np.array([[x0 + gap, y0 + gap], [x1 - gap, y0 + gap], [x1 - gap, y1 - gap], [x0 + gap, y1 - gap]])


@pytest.mark.parametrize("rooms, kind", [
    ([rect(0, 0, 4, 5), rect(4, 0, 9, 5), rect(0, 5, 9, 8)], "rect"),
    ([rect(0, 0, 4, 4), rect(4, 0, 10, 4), rect(0, 4, 4, 9)], "L"),
    ([rect(0, 0, 12, 4), rect(0, 4, 4, 9), rect(8, 4, 12, 9)], "U"),
    ([rect(0, 5, 12, 9), rect(4, 0, 8, 5)], "T"),
    ([rect(0, 0, 6, 4), rect(3, 4, 9, 8)], "Z"),
    ([rect(0, 0, 12, 3), rect(0, 3, 3, 9), rect(9, 3, 12, 9), rect(0, 9, 12, 12)], "other"),  # a courtyard
])
def test_outline_kinds_of_hand_drawn_plans(rooms, kind):
    assert rooms_outline_kind(rooms) == kind


def test_outline_kind_prefers_the_generators_record(val_houses):
    scene = val_houses[0][0]
    assert outline_kind(scene) == "rect"
    assert outline_kind(replace(scene, meta={**scene.meta, "outline": "L"})) == "L"
    assert outline_kind(replace(scene, meta={**scene.meta, "outline": {"kind": "U", "notch_m": [3, 4]}})) == "U"


@pytest.mark.parametrize("world", sorted(worlds.WORLDS))
def test_measured_outlines_agree_with_the_generators_record(world):
    """Where a world's houses record their outline (meta["outline"]), the kind measured from
    the rooms alone is the same: the measure stands for the record where there is none."""
    for i in range(2):
        scene = generate_house_with_topdown(house_seed("val", i), worlds.world_config(world))[0]
        measured = rooms_outline_kind([r.polygon_xy_m for r in scene.rooms])
        assert measured == scene.meta.get("outline", "rect"), (world, i)


def test_zoned_pairs_name_absent_and_unjoined_types():
    def toy(types, joins):
        return NS(rooms=[NS(room_id=i, room_type=t) for i, t in enumerate(types)], doors=[NS(room_ids=j) for j in joins])

    scenes = [toy(["kitchen", "dining_room", "bedroom", "bathroom"], [(0, 1), (2, 0), (3, 0)]),
              toy(["dining_room", "kitchen", "bedroom", "bedroom"], [(1, 0), (2, 3)])]
    zoned = zoned_lifts(scenes, (("kitchen", "dining_room"), ("bathroom", "bedroom"), ("bedroom", "closet")))
    assert zoned["dining_room-kitchen"] == adjacency_lift(scenes)["dining_room-kitchen"]  # the pair's name sorted
    assert zoned["bathroom-bedroom"] == {"openings": 0, "lift": 0.0}  # both types have openings, none between them
    assert zoned["bedroom-closet"] == {"openings": 0, "lift": None}  # no closet in the world


def test_stats_job_on_small_and_on_a_registered_preset(tmp_path, monkeypatch, capsys):
    stats_main(["--world", "small", "--houses", "2", "--split", "val", "--out", str(tmp_path / "small")])
    small = json.loads((tmp_path / "small" / "stats.json").read_text())
    assert small["world"] == "small" and small["houses"] == 2 and "rooms_per_house" in capsys.readouterr().out
    monkeypatch.setitem(worlds.WORLDS, "six_to_eight", SIX_TO_EIGHT)
    stats_main(["--world", "six_to_eight", "--houses", "3", "--split", "val", "--out", str(tmp_path / "p"), "--json", str(tmp_path / "p.json")])
    res = json.loads((tmp_path / "p.json").read_text())
    assert res == json.loads((tmp_path / "p" / "stats.json").read_text())
    assert res["world"] == "six_to_eight" and 6 <= res["rooms_per_house"]["min"] <= res["rooms_per_house"]["max"] <= 8
    rooms = [len(generate_house_with_topdown(house_seed("val", i), SIX_TO_EIGHT)[0].rooms) for i in range(3)]
    assert res["rooms_per_house"]["mean"] == pytest.approx(np.mean(rooms))
    assert set(res) >= {"outline_kinds", "objects_per_house", "zoned_adjacency", "adjacency_lift", "cooccurrence"}
    assert "world: six_to_eight" in (tmp_path / "p" / "config.yaml").read_text()


def test_stats_refuses_an_unknown_world_naming_the_known_ones(tmp_path, capsys):
    with pytest.raises(SystemExit):
        cli.main(["stats", "--world", "mp4d", "--houses", "1", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert "unknown world 'mp4d'" in err and "'small'" in err
    assert not (tmp_path / "stats.json").exists()


def look_around_by_the_navigator(scene, td, spec, nav_cfg):
    """Whether the goal's channel is set at some step of the navigator's own look-around
    (its first look_around_turns + 1 act() calls, ground-truth semantics)."""
    from datagen.world.camera import Pose
    from datagen.world.simulator import SimConfig, Simulator

    nav = Navigator(replace(nav_cfg, strategy="random"))
    sim = Simulator(scene, td, SimConfig(semantic_mode="gt"))
    nav.reset(spec.goal)
    obs = sim.reset(Pose(*spec.start))
    seen = False
    for _ in range(nav_cfg.look_around_turns + 1):
        action = nav.act(obs)
        seen |= bool(nav.mapper.global_map[2 + semantic_index(spec.goal)].any())
        obs = sim.step(action)
    return seen


def test_episode_stats_of_two_val_houses():
    suite = SuiteConfig(world="small", split="val", num_houses=2, episodes_per_house=3)
    res = episode_stats(suite)
    episodes = make_episodes(suite)
    rows = res["rows"]
    assert [r["episode_id"] for r in rows] == [e.episode_id for e in episodes] and res["episodes"] == len(episodes) == 6
    assert [r["geodesic_m"] for r in rows] == [e.geodesic_m for e in episodes]
    assert res["geodesic_m"]["median"] == pytest.approx(np.median([e.geodesic_m for e in episodes]))
    assert res["world"] == "small" and res["look_around_turns"] == NavigatorConfig().look_around_turns
    for r in rows:  # a path is no shorter than the straight line (up to the FMM's half-cell error)
        assert r["goal_euclidean_m"] > 0 and r["geodesic_over_euclidean"] >= 1 - 0.025 / r["goal_euclidean_m"]
    assert 0 <= res["mapped_after_look_around"] <= 1
    assert res["mapped_after_look_around"] == pytest.approx(np.mean([r["mapped_after_look_around"] for r in rows]))
    assert sum(v["episodes"] for v in res["per_goal"].values()) == 6
    assert {r["mapped_after_look_around"] for r in rows} == {True, False}  # these houses have both: both are checked below

    # independent checks, house by house: the ground truth at the start, the straight line
    # to the goal objects' boxes, the navigator's own look-around
    nav_cfg = NavigatorConfig()
    for seed in sorted({e.house_seed for e in episodes}):
        scene, td, gt = load_house(seed, world="small")
        near = findable_distance_maps(suite, scene, td, gt)
        for e, r in zip(episodes, rows):
            if e.house_seed != seed:
                continue
            t = TARGET_CATEGORIES.index(e.goal)
            row, col = td.grid.cell_index(np.array(e.start[:2]))
            assert r["goal_geodesic_m"] == pytest.approx(float(near[t][row, col]))
            ids = findable(scene, e.goal, suite.min_band_overlap_m)
            boxes = [scene.objects[i] for i in sorted(set(ids) | set(supports_of(scene, ids)))]  # what the GT measures to
            to_box = min(np.hypot(max(o.bbox_min_m[0] - e.start[0], e.start[0] - o.bbox_max_m[0], 0),
                                  max(o.bbox_min_m[1] - e.start[1], e.start[1] - o.bbox_max_m[1], 0)) for o in boxes)
            assert r["goal_euclidean_m"] >= to_box - 0.08  # its cells cover the boxes, a cell beyond at most
            assert look_around_by_the_navigator(scene, td, e, nav_cfg) == r["mapped_after_look_around"]
    assert euclidean_to_cells_m(td.grid, np.zeros(td.grid.shape, bool), (0.0, 0.0)) == np.inf


def test_distnav_stats_with_episodes_writes_both(tmp_path, capsys):
    cli.main(["stats", "--houses", "1", "--split", "val", "--episodes", "2", "--episode-split", "val",
              "--episodes-per-house", "2", "--out", str(tmp_path)])
    res = json.loads((tmp_path / "stats.json").read_text())
    assert res["houses"] == 1 and res["episodes"]["episodes"] == 2 and res["episodes"]["houses"] == 1
    out = capsys.readouterr().out
    assert "goals mapped after the look-around" in out and "rooms_per_house" in out
    with pytest.raises(SystemExit):
        cli.main(["stats", "--houses", "1", "--episodes", "-1", "--out", str(tmp_path / "x")])
    assert "--episodes must be >= 0" in capsys.readouterr().err


def test_episode_stats_over_worker_processes_are_the_same_rows(tmp_path, capsys):
    """--workers spreads the sample's houses over processes: the same rows in the same
    order; --episode-first-house starts the sample at a later house, as a suite's
    --first-house does."""
    suite = SuiteConfig(world="small", split="val", first_house=2, num_houses=3, episodes_per_house=2)
    one = episode_stats(suite)
    two = episode_stats(suite, workers=2)
    assert two == one and [r["episode_id"] for r in one["rows"]] == [e.episode_id for e in make_episodes(suite)]
    cli.main(["stats", "--world", "small", "--houses", "1", "--split", "val", "--episodes", "6", "--episode-split", "val",
              "--episodes-per-house", "2", "--episode-first-house", "2", "--workers", "2", "--out", str(tmp_path)])
    res = json.loads((tmp_path / "stats.json").read_text())["episodes"]
    assert res["first_house"] == 2 and res["rows"] == one["rows"]
    capsys.readouterr()
    with pytest.raises(SystemExit):
        cli.main(["stats", "--houses", "1", "--episodes", "2", "--workers", "0", "--out", str(tmp_path / "x")])
    assert "--workers must be >= 1" in capsys.readouterr().err
