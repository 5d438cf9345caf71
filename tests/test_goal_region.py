"""A goal object standing on low furniture (a tv at the back of its stand): the mapper's
`tall` cells, the navigator's goal region (the target plus the low obstacle it stands on),
and an episode that stops by it, on a hand-made scene with an independent expectation."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from datagen.explore.mapper import OBSTACLE
from datagen.spec import MOVE_FORWARD, STOP
from datagen.world.camera import Pose
from datagen.world.categories import semantic_index, target_index
from datagen.world.geodesic import target_distance_maps
from datagen.world.simulator import SimConfig, Simulator
from datagen.world.topdown import compute_topdown
from navigator.agent.config import NavigatorConfig
from navigator.agent.navigator import Navigator
from navigator.agent.targets import nearest_cell_m
from navigator.eval.oracles import OracleDistance

STAND = (-0.6, 1.58, 0.6, 2.0)  # x0, y0, x1, y1: a 1.2 x 0.42 x 0.5 m tv stand against the wall
WALL = (-2.0, 2.0, 2.0, 2.12)  # 0.12 m thick, 2.5 m high, behind the stand
TV_Y = 1.95  # the screen (0.06 m deep) at the back of the stand: 0.37 m behind its front edge
START = Pose(0.0, -0.4, 90.0)  # facing the stand, 2 m from its front edge


def tv_room(kit):
    kit.floor(-2.0, -1.5, 2.0, 2.0)
    kit.wall(*WALL)
    for x in (-2.12, 2.0):  # side walls close the room (their far sides are off the floor)
        kit.wall(x, -1.5, x + 0.12, 2.12)
    x0, y0, x1, y1 = STAND
    stand = kit.obj(None, ((x0 + x1) / 2, (y0 + y1) / 2), (x1 - x0, y1 - y0, 0.5), kind="tv_stand")
    kit.obj("tv", (0.0, TV_Y), (1.0, 0.06, 0.6), z0=0.5, support=stand, kind="tv")
    scene = kit.build("tv on a stand")
    td = compute_topdown(scene)
    return scene, td, target_distance_maps(scene, td)


def cell_centres(nav):
    """World X[r, c], Y[r, c] of the global map's cell centres."""
    xy = nav.mapper.grid.cell_center_m(*np.indices(nav.mapper.global_map.shape[1:]))
    return xy[..., 0], xy[..., 1]


def inside(X, Y, box, pad):
    x0, y0, x1, y1 = box
    return (X >= x0 - pad) & (X <= x1 + pad) & (Y >= y0 - pad) & (Y <= y1 + pad)


def look(scene, td, nav, poses):
    sim = Simulator(scene, td, SimConfig(semantic_mode="gt"))
    nav.reset("tv")
    for p in poses:
        nav.act(sim.reset(p))
    return sim


def test_tall_marks_the_wall_and_the_screen_but_not_the_stand(scene_kit):
    scene, td, _ = tv_room(scene_kit())
    nav = Navigator(NavigatorConfig(strategy="random"))
    look(scene, td, nav, [START, Pose(-0.5, -0.2, 70.0), Pose(0.5, -0.2, 110.0)])
    X, Y = cell_centres(nav)
    obstacle, tall = nav.mapper.global_map[OBSTACLE], nav.mapper.tall
    c = nav.mapper.config.cell_size_m
    wall = obstacle & inside(X, Y, WALL, c) & (np.abs(X) < 1.8)
    front = obstacle & inside(X, Y, (STAND[0], STAND[1], STAND[2], STAND[1] + 0.15), c) & ~inside(X, Y, WALL, c)
    assert wall.sum() > 20 and front.sum() > 20
    assert tall[wall].mean() > 0.9, "the wall seen at camera height is tall"
    assert not tall[front].any(), "the 0.5 m stand's front is low"
    assert (tall & ~obstacle).sum() == 0, "tall is a property of obstacle cells"


def test_goal_region_adds_the_stand_within_reach_but_not_the_wall(scene_kit):
    scene, td, _ = tv_room(scene_kit())
    nav = Navigator(NavigatorConfig(strategy="random"))
    look(scene, td, nav, [START, Pose(0.0, 0.2, 90.0)])
    target = nav.target_mask()
    assert target.sum() >= nav.config.min_target_cells
    region = nav.goal_region(target)
    X, Y = cell_centres(nav)
    c = nav.mapper.config.cell_size_m
    added = region & ~target
    stand_front = inside(X, Y, (STAND[0], STAND[1], STAND[2], STAND[1] + 0.1), c / 2)
    assert (added & stand_front).sum() > 10, "the stand's front edge joins the goal"
    assert not (added & nav.mapper.tall).any() and not (added & inside(X, Y, WALL, 0)).any()
    assert (added & ~nav.mapper.global_map[OBSTACLE]).sum() == 0, "only obstacle cells are added"
    # within reach of the target cells, Euclidean, measured independently
    tr, tc = np.nonzero(target)
    ar, ac = np.nonzero(added)
    d = np.hypot(ar[:, None] - tr[None, :], ac[:, None] - tc[None, :]).min(axis=1) * c
    assert d.max() <= nav.config.support_reach_m + 1e-9
    # a low obstacle within reach but apart (a free gap of 4 cells from the stand) stays
    # out; joined to the stand, it comes in
    stray = inside(X, Y, (0.8, 1.85, 0.9, 1.95), 0) & ~nav.mapper.tall
    assert stray.any() and not (stray & nav.mapper.global_map[OBSTACLE]).any()
    nav.mapper.global_map[OBSTACLE] |= stray
    assert not (nav.goal_region(target) & stray).any()
    bridge = inside(X, Y, (0.55, 1.85, 0.85, 1.95), 0) & ~nav.mapper.tall
    nav.mapper.global_map[OBSTACLE] |= bridge
    assert (nav.goal_region(target) & stray).any()
    assert not nav.goal_region(np.zeros_like(target)).any()
    # no reach: the region is the target
    nav2 = Navigator(replace(NavigatorConfig(strategy="random"), support_reach_m=0.0))
    look(scene, td, nav2, [START, Pose(0.0, 0.2, 90.0)])
    t2 = nav2.target_mask()
    np.testing.assert_array_equal(nav2.goal_region(t2), t2)


def run(scene, td, gt, reach_m: float, max_steps: int = 60):
    cfg = replace(NavigatorConfig(strategy="oracle"), support_reach_m=reach_m)
    nav = Navigator(cfg, OracleDistance(gt, td.grid))
    sim = Simulator(scene, td, SimConfig(semantic_mode="gt"))
    nav.reset("tv")
    obs = sim.reset(START)
    for step in range(max_steps):
        action = nav.act(obs)
        if action == STOP:
            r, c = td.grid.cell_index(np.array([obs.pose.x_m, obs.pose.y_m]))
            return step, float(gt[target_index("tv"), r, c])
        obs = sim.step(action)
    return None, None


def test_an_episode_stops_by_the_tv_at_the_back_of_its_stand(scene_kit):
    scene, td, gt = tv_room(scene_kit())
    step, d = run(scene, td, gt, NavigatorConfig().support_reach_m)
    assert step is not None, "no STOP by a tv in plain view"
    assert d <= 1.0, f"stopped {d:.2f} m from the tv (success is 1 m)"
    # without the support the screen's cells are cut off from the floor: no STOP at all
    step0, _ = run(scene, td, gt, 0.0)
    assert step0 is None


def test_bad_support_reach_raises():
    with pytest.raises(ValueError, match="radii"):
        NavigatorConfig(support_reach_m=-0.1)


def test_goal_region_never_bridges_a_tall_cell():
    """Hand-set map: a target row, one tall (wall) row beside it, low furniture behind: the
    region stops at the wall; the same gap without the wall is bridged (a sampling gap)."""
    nav = Navigator(NavigatorConfig(strategy="random"))
    n = nav.mapper.global_map.shape[1]
    target = np.zeros((n, n), bool)
    target[100, 100:110] = True
    obstacle = nav.mapper.global_map[OBSTACLE]
    obstacle[100, 100:110] = True
    obstacle[102:104, 100:110] = True  # low furniture 2 cells beyond, within 0.45 m
    obstacle[101, 90:120] = True  # the wall between, longer than both
    nav.mapper.tall[101, 90:120] = True
    region = nav.goal_region(target)
    assert not region[101:104].any()
    nav.mapper.tall[101] = False
    obstacle[101] = False  # a free (unsampled) row: bridged
    region = nav.goal_region(target)
    assert region[102:104, 100:110].all() and not region[101].any()


def chair_room(kit):
    kit.floor(-2.0, -1.5, 2.0, 2.0)
    kit.obj("chair", (0.0, 1.4), (0.45, 0.45, 0.9), kind="chair")
    scene = kit.build("a chair")
    td = compute_topdown(scene)
    return scene, td


def approach(scene, td, goal: str, cfg: NavigatorConfig, planner_m: tuple[float, float], straight_m: tuple[float, float]):
    """Drive the Oracle towards `goal`; at the first forward step of the target approach
    whose planner distance (to the goal region) and straight-line distance (to the goal's
    cells) lie in the given ranges, the robot reports no motion (the same observation
    again, as a blocked base does). Returns (action after the bump, navigator, the
    planner distance the blocked step was taken from)."""
    nav = Navigator(replace(cfg, strategy="oracle"), OracleDistance(target_distance_maps(scene, td), td.grid))
    sim = Simulator(scene, td, SimConfig(semantic_mode="gt"))
    nav.reset(goal)
    obs = sim.reset(START)
    for _ in range(60):
        action = nav.act(obs)
        assert action != STOP, f"stopped before the bump, {nav.target_distance_m:.2f} m from the region"
        if nav.mode == "target" and action == MOVE_FORWARD:
            rc = nav.mapper.agent_rc(obs.pose)
            straight = nearest_cell_m(nav.target_mask(), rc, nav.config.planner.cell_size_m)
            d = nav.target_distance_m
            if planner_m[0] < d <= planner_m[1] and straight_m[0] < straight <= straight_m[1]:
                return nav.act(obs), nav, d  # blocked: the pose did not change
        obs = sim.step(action)
    raise AssertionError(f"no forward step of the approach within {planner_m} / {straight_m} m")


def test_a_blocked_step_close_to_the_goal_stops(scene_kit):
    """A forward step towards the mapped chair that the robot reports blocked: STOP when
    it was taken within blocked_stop_radius_m (0.8 m) of it; the approach goes on when it
    was farther, and with the rule off (0)."""
    scene, td = chair_room(scene_kit())
    cfg = NavigatorConfig()
    stop_r, near_r = cfg.planner.stop_radius_m, cfg.blocked_stop_radius_m
    action, nav, d = approach(scene, td, "chair", cfg, (stop_r, near_r), (0.0, near_r))
    assert action == STOP and nav.mode == "stop" and nav.collisions == 1
    assert nav.target_distance_m > d, "the bump's mark closed the straight way: the rule reads the distance before it"
    action, nav, _ = approach(scene, td, "chair", cfg, (near_r + 0.1, 3.0), (0.0, 9.0))
    assert action != STOP and nav.mode == "target" and nav.collisions == 1
    action, nav, _ = approach(scene, td, "chair", replace(cfg, blocked_stop_radius_m=0.0), (stop_r, near_r), (0.0, near_r))
    assert action != STOP and nav.mode == "target" and nav.collisions == 1


def test_a_blocked_step_near_the_region_but_not_the_object_goes_on(scene_kit):
    """The tv stands 0.37 m behind its stand's front edge: a blocked step within 0.8 m of
    the region (the stand) but farther from the screen's cells goes on, as for a chair
    whose region holds the table beside it."""
    scene, td, _ = tv_room(scene_kit())
    cfg = NavigatorConfig()
    action, nav, _ = approach(scene, td, "tv", cfg, (cfg.planner.stop_radius_m, cfg.blocked_stop_radius_m), (cfg.blocked_stop_radius_m, 9.0))
    assert action != STOP and nav.mode == "target" and nav.collisions == 1

def test_bad_blocked_stop_radius_raises():
    with pytest.raises(ValueError, match="radii"):
        NavigatorConfig(blocked_stop_radius_m=-0.5)


@pytest.mark.parametrize("plural", [False, True])
def test_target_plurality_drops_cells_another_category_won(scene_kit, plural):
    """The tv seen in two frames is the target; when another category (as a detector's
    confusion would) has more votes on part of its cells, target_plurality drops that part
    and keeps the rest; without it every trusted cell stays."""
    scene, td, _ = tv_room(scene_kit())
    nav = Navigator(replace(NavigatorConfig(strategy="random"), target_plurality=plural))
    look(scene, td, nav, [START, Pose(0.0, 0.2, 90.0)])
    before = nav.target_mask()
    assert before.sum() >= 2 * nav.config.min_target_cells
    cells = np.argwhere(before)
    won = np.zeros_like(before)
    won[tuple(cells[: len(cells) // 2].T)] = True  # half the tv's cells
    tv = nav.votes[target_index("tv")]
    nav.votes[semantic_index("refrigerator")] = np.where(won, tv + 1, 0)  # one frame more than the tv there
    after = nav.target_mask()
    if plural:
        assert not (after & won).any() and (after == (before & ~won)).all()
    else:
        assert (after == before).all()
