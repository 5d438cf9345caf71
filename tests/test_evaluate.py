"""The evaluation suite: episode lists (navigator/eval/episodes.py) and `make eval` end to end
(navigator/eval/evaluate.py) on one test house with a tiny untrained export."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from datagen.world.categories import TARGET_CATEGORIES, target_index
from datagen.world.geodesic import target_distance_maps
from datagen.world.houses import SPLIT_SEEDS, house_seed
from datagen.world.topdown import compute_topdown
from navigator.eval.episodes import (
    EpisodeSpec,
    SuiteConfig,
    findable,
    findable_distance_maps,
    house_episodes,
    load_episodes,
    load_house,
    make_episodes,
    save_episodes,
)
from navigator.eval.evaluate import evaluate, main
from navigator.eval.runner import DEFAULT_METHODS, EvalConfig

PARTITION = (1.0, 2.0, 4.0, 8.0, math.inf)


@pytest.fixture(scope="session")
def tiny_export_eval(tmp_path_factory):
    import torch

    from model.export import ExportConfig, save_export
    from model.network import DistanceUNet, UNetConfig

    torch.manual_seed(0)
    net = DistanceUNet(UNetConfig(width=4))
    folder = tmp_path_factory.mktemp("export_eval") / "tiny"
    save_export(net.eval(), folder, ExportConfig(network=net.config, partition_m=PARTITION))
    return folder


# -- episodes ------------------------------------------------------------------------------
SUITE = SuiteConfig(world="small", num_houses=2, episodes_per_house=4, seed=3)


@pytest.fixture(scope="module")
def suite_episodes():
    return make_episodes(SUITE)


def test_make_episodes_is_deterministic_and_seeded(suite_episodes):
    assert len(suite_episodes) == SUITE.num_houses * SUITE.episodes_per_house
    assert make_episodes(SUITE) == suite_episodes
    other = make_episodes(SuiteConfig(world="small", num_houses=2, episodes_per_house=4, seed=4))
    assert [e.start for e in other] != [e.start for e in suite_episodes]
    # ids: house seed * 100 + the index in the house (unique across suites and splits)
    assert [e.episode_id for e in suite_episodes] == [s * 100 + k for s in (1_100_000, 1_100_001) for k in range(4)]


def test_episodes_are_in_test_houses(suite_episodes):
    lo, hi = SPLIT_SEEDS["test"]
    assert all(lo <= e.house_seed < hi for e in suite_episodes)
    assert sorted({e.house_seed for e in suite_episodes}) == [lo, lo + 1]
    eps = make_episodes(SuiteConfig(world="small", first_house=5, num_houses=1, episodes_per_house=1))
    assert [e.house_seed for e in eps] == [lo + 5]
    val = make_episodes(SuiteConfig(world="small", split="val", num_houses=1, episodes_per_house=1))
    assert SPLIT_SEEDS["val"][0] <= val[0].house_seed < SPLIT_SEEDS["val"][1]


def test_starts_are_outside_the_margin_and_geodesic_matches(suite_episodes):
    min_d = SUITE.success_distance_m + SUITE.min_start_margin_m
    houses = {}
    for e in suite_episodes:
        if e.house_seed not in houses:
            houses[e.house_seed] = load_house(e.house_seed, world="small")
        scene, td, gt = houses[e.house_seed]
        near = findable_distance_maps(SUITE, scene, td, gt)
        r, c = td.grid.cell_index(np.array(e.start[:2]))
        assert td.traversable[r, c]
        t = target_index(e.goal)
        d = float(near[t, r, c])
        assert math.isfinite(d) and d >= min_d and gt[t, r, c] >= min_d
        assert e.geodesic_m == pytest.approx(d - SUITE.success_distance_m, abs=1e-6)
        assert 0.0 <= e.start[2] < 360.0


def test_goals_above_the_semantic_band_are_not_findable(scene_kit):
    """Plants on a 0.9 m counter never reach the mapper's band (0.25 .. 0.89 m): they are
    no episode's goal and l is measured to the findable plant on the floor."""
    kit = scene_kit()
    kit.floor(-3.0, -1.0, 3.0, 1.0)
    counter = kit.obj(None, (-2.0, 0.0), (1.0, 0.6, 0.9), kind="counter")
    high = kit.obj("potted plant", (-2.0, 0.0), (0.2, 0.2, 0.3), z0=0.9, support=counter, kind="small_plant")
    low = kit.obj("potted plant", (2.5, 0.0), (0.4, 0.4, 1.0), kind="potted_plant")
    chair = kit.obj("chair", (0.0, 0.7), (0.45, 0.45, 0.9))
    scene = kit.build()
    td = compute_topdown(scene)
    gt = target_distance_maps(scene, td)
    assert findable(scene, "potted plant", 0.1) == [low]
    assert findable(scene, "chair", 0.1) == [chair]
    assert high not in findable(scene, "potted plant", 0.0)  # above the band by 0.01 m
    near = findable_distance_maps(SUITE, scene, td, gt)
    p = target_index("potted plant")
    # independent: the ground truth of a scene without the counter plant
    kit2 = scene_kit()
    kit2.floor(-3.0, -1.0, 3.0, 1.0)
    kit2.obj(None, (-2.0, 0.0), (1.0, 0.6, 0.9), kind="counter")
    kit2.obj("potted plant", (2.5, 0.0), (0.4, 0.4, 1.0), kind="potted_plant")
    kit2.obj("chair", (0.0, 0.7), (0.45, 0.45, 0.9))
    scene2 = kit2.build()
    want = target_distance_maps(scene2, compute_topdown(scene2))[p]
    np.testing.assert_allclose(near[p], want, atol=1e-5)
    np.testing.assert_array_equal(near[target_index("chair")], gt[target_index("chair")])
    assert np.isinf(near[target_index("tv")]).all()
    # with every plant above the band the category is not usable at all
    kit3 = scene_kit()
    kit3.floor(-3.0, -1.0, 3.0, 1.0)
    c3 = kit3.obj(None, (-2.0, 0.0), (1.0, 0.6, 0.9), kind="counter")
    kit3.obj("potted plant", (-2.0, 0.0), (0.2, 0.2, 0.3), z0=0.9, support=c3, kind="small_plant")
    kit3.obj("chair", (2.0, 0.0), (0.45, 0.45, 0.9))
    scene3 = kit3.build()
    td3 = compute_topdown(scene3)
    gt3 = target_distance_maps(scene3, td3)
    assert np.isfinite(gt3[p]).any() and np.isinf(findable_distance_maps(SUITE, scene3, td3, gt3)[p]).all()


def test_goals_cycle_through_categories(suite_episodes):
    """Each house starts the cycle at (its index in the split * episodes per house) mod 6,
    where it would stand had every earlier house every category; then the next present."""
    min_d = SUITE.success_distance_m + SUITE.min_start_margin_m
    expected = []
    for i in range(SUITE.num_houses):
        nxt = i * SUITE.episodes_per_house % 6
        scene, td, gt = load_house(house_seed("test", i), world="small")
        near = findable_distance_maps(SUITE, scene, td, gt)
        ok = np.isfinite(near) & (near >= min_d) & (gt >= min_d)
        present = [t for t in range(6) if ok[t][td.traversable].any()]
        assert len(present) >= 3
        for _ in range(SUITE.episodes_per_house):
            t = next((nxt + j) % 6 for j in range(6) if (nxt + j) % 6 in present)
            expected.append(TARGET_CATEGORIES[t])
            nxt = (t + 1) % 6
    assert [e.goal for e in suite_episodes] == expected
    assert len({e.goal for e in suite_episodes}) >= 4  # the cycle spreads the goals
    # house 1 of a suite that starts there begins the cycle where it does in the suite from house 0
    scene, td, gt = load_house(house_seed("test", 1), world="small")
    alone = house_episodes(SuiteConfig(world="small", first_house=1, num_houses=1, episodes_per_house=4, seed=3), 0, scene, td, gt)
    assert alone == suite_episodes[4:]


def test_episodes_round_trip(tmp_path, suite_episodes):
    path = save_episodes(tmp_path / "sub" / "episodes.json", SUITE, suite_episodes)
    cfg, eps = load_episodes(path)
    assert cfg == SUITE and eps == suite_episodes
    assert all(isinstance(e, EpisodeSpec) and isinstance(e.start, tuple) for e in eps)


@pytest.mark.parametrize("text", ["{not json", json.dumps({"suite": {}}), json.dumps({"suite": {"split": "train"}, "episodes": []}),
                                  json.dumps({"suite": {}, "episodes": [{"episode_id": 0}]})])
def test_corrupted_episode_file(tmp_path, text):
    path = tmp_path / "episodes.json"
    path.write_text(text)
    with pytest.raises(ValueError) as e:
        load_episodes(path)
    assert str(path) in str(e.value)
    with pytest.raises(ValueError, match="missing"):
        load_episodes(tmp_path / "missing.json")


def test_suite_config_validation():
    with pytest.raises(ValueError, match="train"):
        SuiteConfig(world="small", split="train")
    with pytest.raises(ValueError, match="'nope'"):
        SuiteConfig(world="small", split="nope")
    for bad in ({"num_houses": 0}, {"episodes_per_house": 0}, {"success_distance_m": 0.0}, {"max_steps": 0}):
        with pytest.raises(ValueError):
            SuiteConfig(**bad)


def test_a_navigator_band_other_than_the_suites_is_refused():
    """Findable goals assume the default semantic band: a navigator whose camera sits at
    1.2 m would be scored on episodes picked for another map."""
    from datagen.explore.mapper import MapperConfig
    from datagen.world.camera import CameraConfig
    from navigator.agent.config import NavigatorConfig

    nav = NavigatorConfig(mapper=MapperConfig(camera=CameraConfig(height_m=1.2)))
    with pytest.raises(ValueError, match=r"0\.25\.\.1\.21 m.*0\.25\.\.0\.89 m"):
        EvalConfig(navigator=nav)
    EvalConfig(navigator=NavigatorConfig())  # the default band is fine


def test_the_report_compares_ours_with_the_baselines_and_the_oracle_with_random():
    from navigator.eval.evaluate import comparisons

    every = comparisons(DEFAULT_METHODS, ("detector", "gt_map", "gt"))
    assert every[:5] == [
        ("Ours-CF", ["FrontierExp", "RandomExp"]), ("Ours-PP", ["RandomExp"]), ("Ours-DEF", ["RandomExp"]),
        ("Oracle", ["RandomExp"]), ("Ours-CF", ["Oracle"]),
    ]
    assert every[5:10] == [(f"{a}-GT", [f"{b}-GT" for b in bs]) for a, bs in every[:5]]  # the paper's -GT
    assert every[10:] == [(f"{a}-GTsensor", [f"{b}-GTsensor" for b in bs]) for a, bs in every[:5]]
    assert comparisons(("RandomExp", "Ours-CF"), ("detector",)) == [("Ours-CF", ["RandomExp"])]
    assert comparisons(("Ours-DEF", "Ours-DEF-oracle"), ("gt_map",)) == [("Ours-DEF-GT", ["Ours-DEF-oracle-GT"])]
    assert comparisons(("Oracle", "Ours-PP"), ("detector",)) == []  # no baseline ran


# -- evaluate end to end -------------------------------------------------------------------
def eval_config(export, out, workers):
    return EvalConfig(
        export=str(export), out=str(out), suite=SuiteConfig(world="small", num_houses=1, episodes_per_house=2, max_steps=25),
        methods=("RandomExp", "Ours-CF"), semantics=("detector",), workers=workers, figures=1,
    )


@pytest.fixture(scope="module")
def eval_runs(tiny_export_eval, tmp_path_factory):
    root = tmp_path_factory.mktemp("eval")
    out = {}
    for workers in (1, 2):
        cfg = eval_config(tiny_export_eval, root / f"w{workers}", workers)
        overwrite = False
        if workers == 2:  # a figure an earlier run left in the folder: refused, then replaced with --overwrite
            (root / "w2" / "figures").mkdir(parents=True)
            (root / "w2" / "figures" / "Ours-CF_ep999_chair.mp4").write_bytes(b"old")
            with pytest.raises(FileExistsError, match=r"not empty \(figures\)"):
                evaluate(cfg, progress=False)
            overwrite = True
        out[workers] = (cfg, evaluate(cfg, progress=False, overwrite=overwrite))
    return out


def test_evaluate_writes_report_results_and_figures(eval_runs):
    cfg, res = eval_runs[1]
    out = Path(cfg.out)
    md = (out / "report.md").read_text()
    rows = [line for line in md.splitlines() if line.startswith("|")]
    assert any("RandomExp" in r for r in rows) and any("Ours-CF" in r for r in rows)
    assert "## Paired differences" in md
    assert "Ours-CF" in md.split("## Paired differences")[1].split("##")[0]
    data = json.loads((out / "results.json").read_text())
    recs = data["records"]
    seed = SPLIT_SEEDS["test"][0]
    assert sorted((r["method"], r["episode_id"]) for r in recs) == [(m, e) for m in ("Ours-CF", "RandomExp") for e in (seed * 100, seed * 100 + 1)]
    for r in recs:
        assert r["semantics"] == "detector" and r["house_seed"] == SPLIT_SEEDS["test"][0]
        assert 1 <= r["steps"] <= 25 and 0.0 <= r["spl"] <= 1.0
        assert r["success"] or r["spl"] == 0.0
    assert len(res["records"]) == 4
    cfg_eps, eps = load_episodes(out / "episodes.json")
    assert cfg_eps == cfg.suite and len(eps) == 2
    stem = f"Ours-CF_ep{eps[0].episode_id}_{eps[0].goal.replace(' ', '-')}"
    figs = out / "figures"
    assert (figs / f"{stem}.mp4").stat().st_size > 0 and (figs / f"{stem}.png").stat().st_size > 0
    assert sorted(p.name for p in figs.iterdir()) == [f"{stem}.mp4", f"{stem}.png"]  # figures=1: one episode
    assert "Distance prediction during navigation (table I)" in md
    # table IV: Ours-CF's per-step stages from its step records, and the rest of the wall clock
    tm = data["timing_ms"]
    assert list(tm) == ["semantic mapping", "distance prediction", "goal selection", "planning", "total", "simulator + evaluator"]
    assert all(tm[k] > 0 for k in ("semantic mapping", "distance prediction", "goal selection", "planning"))
    assert tm["total"] == pytest.approx(sum(list(tm.values())[:4])) and tm["simulator + evaluator"] > 0
    assert "## Timing (table IV)" in md
    setup = md.split("## Setup")[1].split("##")[0]
    assert ("smoothed with a 0.5 m Gaussian; FrontierExp for 50 steps when the explored area grew < 1 m^2 in 50 steps; "
            "single-frame sightings of the goal verified") in setup
    assert md.split("## Figures")[1].strip().splitlines() == [f"- `figures/{stem}.mp4` and `figures/{stem}.png`"]


def test_report_lists_only_this_runs_figures(eval_runs):
    cfg, _ = eval_runs[2]
    out = Path(cfg.out)
    md = (out / "report.md").read_text()
    assert not (out / "figures" / "Ours-CF_ep999_chair.mp4").exists()  # --overwrite cleared figures/
    assert "ep999" not in md and f"Ours-CF_ep{SPLIT_SEEDS['test'][0] * 100}_" in md.split("## Figures")[1]


def test_evaluate_is_independent_of_worker_count(eval_runs):
    def strip(recs):
        return [{k: v for k, v in r.items() if k != "seconds"} for r in recs]

    (c1, r1), (c2, r2) = eval_runs[1], eval_runs[2]
    j1 = json.loads((Path(c1.out) / "results.json").read_text())["records"]
    j2 = json.loads((Path(c2.out) / "results.json").read_text())["records"]
    assert len(j1) == 4 and strip(j1) == strip(j2)
    assert strip(r1["records"]) == strip(r2["records"])


def test_ray_backend_gives_the_same_records(eval_runs, tmp_path):
    import ray  # installed with the [ray] extra, which `make test` installs

    c1, _ = eval_runs[1]
    cfg = replace(c1, out=str(tmp_path / "ray"), figures=0)
    try:
        res = evaluate(cfg, progress=False, backend="ray")
    finally:
        ray.shutdown()
    strip = lambda recs: [{k: v for k, v in r.items() if k != "seconds"} for r in recs]  # noqa: E731
    assert strip(res["records"]) == strip(eval_runs[1][1]["records"])
    with pytest.raises(ValueError, match="backend"):
        evaluate(cfg, progress=False, backend="slurm")


def test_main_rejects_missing_export(tmp_path, capsys):
    missing = tmp_path / "no_export"
    with pytest.raises(SystemExit) as e:
        main(["--export", str(missing), "--out", str(tmp_path / "out"), "--houses", "1", "--methods", "Ours-CF"])
    assert e.value.code != 0
    err = capsys.readouterr().err
    assert str(missing) in err and "config.json" in err
    assert not (tmp_path / "out").exists()


def test_main_rejects_a_bad_stall_setting(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["--out", str(tmp_path / "out"), "--houses", "1", "--methods", "RandomExp", "--stall-window-steps", "-3"])
    assert e.value.code != 0 and "window_steps" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_min_start_margin_flag_makes_a_suite_of_long_episodes(tmp_path, capsys):
    """`--min-start-margin-m 4`: every start is >= 4 m (geodesic, the ground truth's) outside
    the success region, so l >= 4 m; the suite records the margin; a negative one is refused."""
    out = tmp_path / "long"
    main(["--world", "small", "--out", str(out), "--houses", "2", "--episodes-per-house", "3", "--methods", "RandomExp",
          "--semantics", "gt_map", "--max-steps", "3", "--workers", "1", "--figures", "0", "--min-start-margin-m", "4"])
    suite, eps = load_episodes(out / "episodes.json")
    assert suite.min_start_margin_m == 4.0 and len(eps) == 6
    short = make_episodes(replace(suite, min_start_margin_m=1.0))
    assert min(e.geodesic_m for e in short) < 4.0  # the default suite of these houses has shorter ones
    for e in eps:
        scene, td, gt = load_house(e.house_seed, world="small")
        near = findable_distance_maps(suite, scene, td, gt)
        r, c = td.grid.cell_index(np.array(e.start[:2]))
        assert near[target_index(e.goal), r, c] >= suite.success_distance_m + 4.0
        assert e.geodesic_m >= 4.0
    with pytest.raises(SystemExit) as err:
        main(["--world", "small", "--out", str(tmp_path / "bad"), "--houses", "1", "--methods", "RandomExp",
              "--min-start-margin-m", "-1"])
    assert err.value.code != 0 and "min_start_margin_m" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_unknown_figure_episode_is_refused_before_any_run(tiny_export_eval, tmp_path):
    cfg = replace(eval_config(tiny_export_eval, tmp_path / "figs", 1), figure_episodes=(99,))
    with pytest.raises(ValueError, match=r"figure episodes \[99\]"):
        evaluate(cfg, progress=False)
    assert not (tmp_path / "figs").exists()  # nothing written, not even the folder


def test_the_oracle_is_not_lured_to_a_goal_no_map_can_show(scene_kit):
    """A corridor with a plant on a 0.9 m counter 1.4 m behind the start (out of view) and a
    floor plant 9.9 m ahead, beyond the depth range and its 1 m frontier band (at 6.9 m, on
    an AVX2 CPU, the band came within 1.1 m of it: nearer than the counter plant, so the
    test did not test). The Oracle on the distance to the findable plant (what
    run_house gives it, and what the model is trained on) walks to the floor plant and
    stops there; on the distance to every plant it first walks to the counter, where the
    plant never appears on its map, and its path is longer."""
    from datagen.world.simulator import SimConfig, Simulator
    from navigator.agent.config import NavigatorConfig
    from navigator.agent.navigator import Navigator
    from navigator.eval.oracles import OracleDistance
    from navigator.eval.runner import run_episode

    kit = scene_kit()
    kit.floor(-5.0, -0.8, 8.0, 0.8)
    for x0, y0, x1, y1 in ((-5.12, -0.92, 8.12, -0.8), (-5.12, 0.8, 8.12, 0.92), (-5.12, -0.8, -5.0, 0.8), (8.0, -0.8, 8.12, 0.8)):
        kit.wall(x0, y0, x1, y1)
    counter = kit.obj(None, (-4.5, 0.0), (1.0, 0.6, 0.9), kind="counter")
    kit.obj("potted plant", (-4.5, 0.0), (0.2, 0.2, 0.3), z0=0.9, support=counter, kind="small_plant")
    kit.obj("potted plant", (7.5, 0.0), (0.4, 0.4, 1.0), kind="potted_plant")
    scene = kit.build("corridor")
    td = compute_topdown(scene)
    gt = target_distance_maps(scene, td)
    near = findable_distance_maps(SUITE, scene, td, gt)
    start = (-2.6, 0.0, 0.0)
    r, c = td.grid.cell_index(np.array(start[:2]))
    p = target_index("potted plant")
    assert gt[p, r, c] < 2.5 < near[p, r, c]
    spec = EpisodeSpec(0, 0, "potted plant", start, float(near[p, r, c]) - SUITE.success_distance_m)
    records = {}
    for name, dist in (("findable", near), ("all", gt)):
        # no look-around: it would show the counter end before the first goal is chosen
        nav = Navigator(NavigatorConfig(strategy="oracle", look_around_turns=0), OracleDistance(dist, td.grid))
        sim = Simulator(scene, td, SimConfig(semantic_mode="gt"), rng=np.random.default_rng(0))
        records[name] = run_episode(nav, sim, spec, gt, SUITE)
    found = records["findable"]
    assert found["success"] and found["path_m"] < spec.geodesic_m + 3.0
    assert records["all"]["path_m"] > found["path_m"] + 1.0  # the walk back toward the counter


def test_the_papers_gt_map_is_the_truth_in_the_explored_area_and_the_map_elsewhere():
    """Issue 22: OracleSemanticMap (the "-GT" rows) sets the obstacle and semantic channels
    inside the explored area to the top-down ground truth, and leaves everything else."""
    from datagen.explore.mapper import EXPLORED, MapperConfig, SemanticMapper
    from datagen.world.camera import Pose
    from datagen.world.simulator import SimConfig, Simulator
    from navigator.eval.oracles import OracleSemanticMap

    scene, td, _ = load_house(house_seed("test", 1), world="small")
    free = np.argwhere(td.traversable)
    x, y = td.grid.cell_center_m(*free[len(free) // 2])
    sim = Simulator(scene, td, SimConfig(semantic_mode="detector"), rng=np.random.default_rng(0))
    mapper = SemanticMapper(MapperConfig())
    pose = Pose(float(x), float(y), 0.0)
    obs = sim.reset(pose)
    mapper.reset(pose)
    for heading in (0.0, 120.0, 240.0):
        obs = sim.reset(Pose(float(x), float(y), heading))
        mapper.update(obs.depth_m, obs.semantic, obs.pose)
    before = mapper.global_map.copy()
    OracleSemanticMap(td)(mapper)
    after = mapper.global_map
    explored = before[EXPLORED]
    np.testing.assert_array_equal(after[EXPLORED], before[EXPLORED])
    np.testing.assert_array_equal(after[:, ~explored], before[:, ~explored])  # the constructed map elsewhere
    dr, dc = mapper.grid.offset_in(td.grid)
    rows, cols = np.nonzero(explored)
    truth = np.concatenate([td.obstacle[None], td.semantic])[:, rows + dr, cols + dc]
    np.testing.assert_array_equal(after[[0, *range(2, 17)]][:, rows, cols], truth)  # the truth inside
    assert (after[:, rows, cols] != before[:, rows, cols]).any()  # and it is not what the detector made


def test_old_gt_records_read_as_gtsensor_rows():
    from navigator.eval.records import decode_result

    old = {"kind": "episode", "record": {"method": "Oracle-GT", "semantics": "gt", "episode_id": 1, "goal": "tv",
                                          "success": True, "spl": 0.5, "steps": 9}}
    assert decode_result(old, "x").record["method"] == "Oracle-GTsensor"
    new = {"kind": "episode", "record": {**old["record"], "semantics": "gt_map"}}
    assert decode_result(new, "x").record["method"] == "Oracle-GT"


def test_with_the_true_map_every_mapped_goal_cell_is_a_target():
    """The paper's -GT: a goal cell the true map holds counts, whatever the frames voted."""
    from datagen.world.camera import Pose
    from datagen.world.simulator import SimConfig, Simulator
    from navigator.agent.config import NavigatorConfig
    from navigator.agent.navigator import Navigator
    from navigator.eval.oracles import OracleSemanticMap

    scene, td, _ = load_house(house_seed("test", 1), world="small")
    free = np.argwhere(td.traversable)
    x, y = td.grid.cell_center_m(*free[len(free) // 2])
    navs = {}
    for truth in (False, True):
        nav = Navigator(NavigatorConfig(strategy="frontier"), map_override=OracleSemanticMap(td) if truth else None)
        sim = Simulator(scene, td, SimConfig(semantic_mode="detector"), rng=np.random.default_rng(0))
        goal = next(c for c in ("chair", "bed", "couch", "toilet", "tv", "potted plant") if scene.objects_of(c))
        nav.reset(goal)
        obs = sim.reset(Pose(float(x), float(y), 0.0))
        for _ in range(12):  # the look-around: every cell the frames reach
            obs = sim.step(nav.act(obs)) if nav.mode != "stop" else obs
        navs[truth] = nav
    nav = navs[True]
    mapped = nav.mapper.global_map[nav.goal_channel] & ~nav.ignored
    assert mapped.any()
    np.testing.assert_array_equal(nav.target_mask(), mapped)  # every mapped cell, no vote asked
    assert not nav.sighting_mask().any()
    np.testing.assert_array_equal(nav.model_input(), nav.mapper.local_map)
    assert nav.target_mask().sum() >= navs[False].target_mask().sum()
