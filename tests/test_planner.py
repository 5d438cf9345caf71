"""Frontier / B_exp masks and the FMM planner (navigator/frontier.py, navigator/planner.py).

The planner is driven by a kinematic point agent written here: MOVE_FORWARD moves 5 cells
along the heading if the agent's centre stays clear of the world's obstacles by its
radius (the ground truth's traversable rule) at every cell along the step, else nothing
moves and the step is a collision; turns change the heading by 30 deg.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from datagen.topdown import disk_kernel
from navigator.actions import MOVE_FORWARD, STOP, TURN_LEFT, TURN_RIGHT, Action
from navigator.frontier import frontier_mask, near_frontier_mask
from navigator.planner import FMMPlanner, PlannerConfig

RADIUS_CELLS = 0.18 / 0.05 + 0.5


class PointSim:
    def __init__(self, world_obstacle: np.ndarray, rc, heading_deg: float) -> None:
        grown = cv2.dilate(world_obstacle.astype(np.uint8), disk_kernel(RADIUS_CELLS), borderValue=1)
        self.blocked = grown.astype(bool)
        self.rc = np.asarray(rc, float)
        self.heading_deg = float(heading_deg)
        self.collisions = 0

    def free(self, p) -> bool:
        r, c = int(math.floor(p[0])), int(math.floor(p[1]))
        h, w = self.blocked.shape
        return 0 <= r < h and 0 <= c < w and not self.blocked[r, c]

    def step(self, action: int) -> bool:
        """Apply an action; True when a forward step was blocked."""
        if action == TURN_LEFT:
            self.heading_deg += 30.0
        elif action == TURN_RIGHT:
            self.heading_deg -= 30.0
        elif action == MOVE_FORWARD:
            h = math.radians(self.heading_deg)
            d = np.array([math.sin(h), math.cos(h)])
            if all(self.free(self.rc + k * d) for k in range(1, 6)):
                self.rc = self.rc + 5 * d
                return False
            self.collisions += 1
            return True
        return False


def drive(planner: FMMPlanner, sim: PointSim, obstacle, explored, goal, budget: int):
    """Run plan -> act until STOP or the budget; returns (results, steps)."""
    results = []
    for step in range(budget):
        res = planner.plan(obstacle, explored, goal, sim.rc, sim.heading_deg)
        results.append(res)
        if res.action == STOP:
            return results, step
        if sim.step(res.action):
            planner.record_collision(sim.rc, sim.heading_deg)
    return results, budget


def disk_mask(shape, rc, radius):
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    return (yy + 0.5 - rc[0]) ** 2 + (xx + 0.5 - rc[1]) ** 2 <= radius**2


# --------------------------------------------------------------------------- frontier


def brute_frontier(explored, obstacle):
    h, w = explored.shape
    out = np.zeros_like(explored)
    for r in range(h):
        for c in range(w):
            if explored[r, c] and not obstacle[r, c]:
                for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                    rr, cc = r + dr, c + dc
                    if 0 <= rr < h and 0 <= cc < w and not explored[rr, cc]:
                        out[r, c] = True
    return out


def test_actions_match_habitat():
    assert (STOP, MOVE_FORWARD, TURN_LEFT, TURN_RIGHT) == (0, 1, 2, 3)
    assert Action(2) is Action.TURN_LEFT


def test_frontier_hand_made():
    explored = np.zeros((7, 7), bool)
    explored[1:6, 1:4] = True  # a 5 x 3 explored block
    obstacle = np.zeros_like(explored)
    obstacle[1:6, 3] = True  # its right column is a wall
    f = frontier_mask(explored, obstacle)
    want = np.zeros_like(explored)
    want[1:6, 1] = True  # left column touches unexplored
    want[1, 2] = want[5, 2] = True  # the top and bottom of the middle column
    np.testing.assert_array_equal(f, want)
    # diagonal contact alone is no frontier; the map edge counts as explored by default
    e2 = np.ones((3, 3), bool)
    e2[0, 0] = False
    assert not frontier_mask(e2, np.zeros_like(e2))[1, 1]
    assert not frontier_mask(np.ones((4, 4), bool), np.zeros((4, 4), bool)).any()
    assert frontier_mask(np.ones((4, 4), bool), np.zeros((4, 4), bool), edge_is_unexplored=True)[0].all()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_frontier_and_b_exp_match_brute_force(seed):
    rng = np.random.default_rng(seed)
    h, w = 50, 70
    explored = cv2.dilate((rng.random((h, w)) < 0.02).astype(np.uint8), disk_kernel(6)).astype(bool)
    obstacle = rng.random((h, w)) < 0.1
    f = frontier_mask(explored, obstacle)
    np.testing.assert_array_equal(f, brute_frontier(explored, obstacle))
    fr = np.argwhere(f)
    assert len(fr) > 10
    cells = np.argwhere(np.ones((h, w), bool))
    for radius_m in (1.0, 0.3):
        d2 = ((cells[:, None, :] - fr[None, :, :]) ** 2).sum(-1).min(1)
        # integer squared distances: the 1 m (20 cell) boundary is included exactly
        want = (d2 <= round((radius_m / 0.05) ** 2)).reshape(h, w)
        np.testing.assert_array_equal(near_frontier_mask(explored, obstacle, radius_m, 0.05), want)


def test_b_exp_empty_without_frontier():
    assert not near_frontier_mask(np.zeros((20, 20), bool), np.zeros((20, 20), bool)).any()
    # a fully explored map has no frontier either (the map edge counts as explored)
    assert not near_frontier_mask(np.ones((20, 20), bool), np.zeros((20, 20), bool)).any()


# --------------------------------------------------------------------------- planner


def wall_with_gap():
    """60 x 100 cells: a 4-cell wall across the map at cols 48-51, a 17-cell gap at rows
    40-56; start left and goal right of it, both in the upper part."""
    world = np.zeros((60, 100), bool)
    world[:, 48:52] = True
    world[40:57, 48:52] = False
    goal = disk_mask(world.shape, (10.5, 88.5), 2)
    return world, goal


def test_config_validation():
    with pytest.raises(ValueError):
        PlannerConfig(fallback_dilation_cells=6.0)
    with pytest.raises(ValueError):
        PlannerConfig(turn_threshold_deg=0)
    with pytest.raises(ValueError):
        PlannerConfig(lookahead_cells=0)


def test_drives_through_gap_and_stops():
    world, goal = wall_with_gap()
    planner = FMMPlanner(shape=world.shape)
    sim = PointSim(world, (10.5, 10.5), 0.0)
    results, steps = drive(planner, sim, world, np.ones_like(world), goal, budget=120)
    assert results[-1].action == STOP, f"no STOP in {steps} steps, at {sim.rc}"
    # the straight line is ~78 cells; the detour through the gap ~110 cells = 22 steps
    assert steps < 80
    assert sim.collisions == 0  # the dilation keeps the agent clear of mapped walls
    assert results[-1].distance_m <= planner.config.stop_radius_m
    assert all(r.reachable for r in results)
    # the agent really went through the gap
    assert math.dist(sim.rc, (10.5, 88.5)) < 0.5 / 0.05 + 3
    # distance decreases along the way (the field is a good progress measure)
    d = [r.distance_m for r in results]
    assert d[-1] < d[0] - 3.0
    assert not any(r.failed for r in results)


def test_stop_only_within_radius():
    world, goal = wall_with_gap()
    planner = FMMPlanner(PlannerConfig(stop_radius_m=0.3), shape=world.shape)
    far = planner.plan(world, np.ones_like(world), goal, (10.5, 60.5), 0.0)
    assert far.action != STOP and far.distance_m > 0.3
    near = planner.plan(world, np.ones_like(world), goal, (10.5, 84.5), 0.0)
    assert near.action == STOP and near.distance_m <= 0.3


def test_turns_toward_goal_then_forward():
    shape = (40, 40)
    free = np.zeros(shape, bool)
    goal = disk_mask(shape, (30.5, 20.5), 1)  # straight up in +row (heading 90)
    planner = FMMPlanner(shape=shape)
    assert planner.plan(free, free, goal, (10.5, 20.5), 90.0).action == MOVE_FORWARD
    assert planner.plan(free, free, goal, (10.5, 20.5), 0.0).action == TURN_LEFT
    assert planner.plan(free, free, goal, (10.5, 20.5), 180.0).action == TURN_RIGHT
    assert planner.plan(free, free, goal, (10.5, 20.5), 100.0).action == MOVE_FORWARD  # within 15 deg


def test_agent_next_to_wall_is_never_walled_in():
    """The agent stands 3 cells from a wall, inside the 5-cell dilation: its own square
    stays free and it can still plan away."""
    world = np.zeros((40, 60), bool)
    world[:, 30] = True
    goal = disk_mask(world.shape, (20.5, 5.5), 2)
    planner = FMMPlanner(shape=world.shape)
    res = planner.plan(world, np.ones_like(world), goal, (20.5, 27.5), 0.0)
    assert res.reachable and res.action != STOP and math.isfinite(res.distance_m)


def test_unreachable_goal_never_stops_and_fails():
    world = np.zeros((60, 60), bool)
    world[30:50, 30] = world[30:50, 49] = world[30, 30:50] = world[49, 30:50] = True  # closed box
    goal = disk_mask(world.shape, (40.5, 40.5), 2)
    cfg = PlannerConfig(max_no_progress_steps=12)
    planner = FMMPlanner(cfg, shape=world.shape)
    sim = PointSim(world, (10.5, 10.5), 0.0)
    for step in range(40):
        res = planner.plan(world, np.ones_like(world), goal, sim.rc, sim.heading_deg)
        assert not res.reachable and res.action != STOP and res.distance_m == math.inf
        if res.failed:
            break
        sim.step(res.action)
    assert res.failed and step == cfg.max_no_progress_steps - 1
    assert planner.goal_failed
    planner.reset_goal()  # a new goal starts from zero
    assert not planner.goal_failed and planner.no_progress_steps == 0
    # an empty goal mask is unreachable too, and fails the same way
    for _ in range(cfg.max_no_progress_steps):
        res = planner.plan(world, np.ones_like(world), np.zeros_like(world), sim.rc, sim.heading_deg)
        assert not res.reachable and res.action != STOP
    assert res.failed


def test_goal_inside_obstacle_is_reachable():
    """An object goal: its cells are obstacles; the front leaves them through the free
    cells around, and the agent stops beside it."""
    world = np.zeros((50, 50), bool)
    world[22:28, 35:41] = True  # the object
    goal = world.copy()
    planner = FMMPlanner(shape=world.shape)
    sim = PointSim(world, (25.5, 5.5), 0.0)
    results, steps = drive(planner, sim, world, np.ones_like(world), goal, budget=60)
    assert results[-1].action == STOP and sim.collisions == 0


def test_collision_marks_cells_ahead():
    planner = FMMPlanner(shape=(50, 50))
    planner.record_collision((25.5, 25.5), 0.0)  # facing +col
    assert planner.collision_map[25, 29] and planner.collision_map[25, 30]
    assert planner.collision_map.sum() == 2
    planner.record_collision((25.5, 25.5), 0.0)  # again at the same spot: wider
    assert planner.collision_map[24:27, 29:31].all() and planner.collision_map.sum() == 6
    planner.record_collision((10.5, 10.5), 90.0)  # elsewhere, facing +row: narrow again
    assert planner.collision_map[14, 10] and planner.collision_map[15, 10]
    assert planner.collision_map.sum() == 8
    planner.reset((50, 50))
    assert not planner.collision_map.any()


def test_invisible_wall_is_learned_by_collisions():
    """The world has a wall the map never shows; the agent bumps, marks, goes around."""
    world = np.zeros((80, 80), bool)
    world[:56, 40:42] = True  # the gap is rows 56-79
    empty = np.zeros_like(world)
    goal = disk_mask(world.shape, (20.5, 70.5), 2)
    planner = FMMPlanner(shape=world.shape)
    sim = PointSim(world, (20.5, 10.5), 0.0)
    first_mark = None
    results = []
    for step in range(400):
        res = planner.plan(empty, empty, goal, sim.rc, sim.heading_deg)
        results.append(res)
        if res.action == STOP:
            break
        if sim.step(res.action):
            if first_mark is None:
                h = math.radians(sim.heading_deg)
                ahead = sim.rc + 4.5 * np.array([math.sin(h), math.cos(h)])
                planner.record_collision(sim.rc, sim.heading_deg)
                first_mark = tuple(int(v) for v in np.floor(ahead))
                assert planner.collision_map[first_mark]
                continue
            planner.record_collision(sim.rc, sim.heading_deg)
    assert first_mark is not None and sim.collisions >= 1
    assert results[-1].action == STOP, f"stuck at {sim.rc} after {sim.collisions} collisions"
    assert sim.rc[1] > 42  # it is past the wall


def test_progress_counter_rebases_on_map_change():
    """A wall that appears on the map raises the distance; walking the detour still counts
    as progress, so the goal is not failed while the agent goes around."""
    world, goal = wall_with_gap()
    planner = FMMPlanner(PlannerConfig(max_no_progress_steps=15), shape=world.shape)
    sim = PointSim(world, (10.5, 10.5), 0.0)
    empty = np.zeros_like(world)
    seen = np.zeros_like(world)
    for step in range(150):
        # the map shows the wall only once the agent is within 1.5 m of it
        seen |= world & disk_mask(world.shape, sim.rc, 30)
        res = planner.plan(seen, empty, goal, sim.rc, sim.heading_deg)
        assert not res.failed, f"failed at step {step}"
        if res.action == STOP:
            break
        if sim.step(res.action):
            planner.record_collision(sim.rc, sim.heading_deg)
    assert res.action == STOP


def test_field_is_reused_until_the_map_changes_within_reach(monkeypatch):
    """replan_every_steps: the FMM field is reused while nothing near the agent changed,
    and recomputed at once when an obstacle appears within a step of it, on a collision,
    or on a new goal."""
    import navigator.planner as planner_module

    calls = []
    real = planner_module.fmm_distance
    monkeypatch.setattr(planner_module, "fmm_distance", lambda *a, **k: calls.append(1) or real(*a, **k))
    shape = (120, 120)
    explored = np.zeros(shape, bool)
    explored[20:100, 20:100] = True
    obstacle = np.zeros(shape, bool)
    goal = disk_mask(shape, (60.5, 95.5), 2)
    planner = FMMPlanner(PlannerConfig(replan_every_steps=4), shape=shape)
    for _ in range(3):
        planner.plan(obstacle, explored, goal, (60.5, 30.5), 0.0)
    assert len(calls) == 1  # reused for the next steps
    far = obstacle.copy()
    far[20, 90] = True  # a change far from the agent waits for the scheduled replan
    planner.plan(far, explored, goal, (60.5, 30.5), 0.0)
    assert len(calls) == 1
    planner.plan(far, explored, goal, (60.5, 30.5), 0.0)  # age 4: scheduled replan
    assert len(calls) == 2
    near = far.copy()
    near[60, 36] = True  # right ahead of the agent: replan at once
    planner.plan(near, explored, goal, (60.5, 30.5), 0.0)
    assert len(calls) == 3
    planner.record_collision((60.5, 30.5), 0.0)
    planner.plan(near, explored, goal, (60.5, 30.5), 0.0)
    assert len(calls) == 4
    planner.plan(near, explored, disk_mask(shape, (30.5, 95.5), 2), (60.5, 30.5), 0.0)
    assert len(calls) == 5
    # replan_every_steps=1 is SemExp's every-step replanning
    every = FMMPlanner(PlannerConfig(replan_every_steps=1), shape=shape)
    calls.clear()
    for _ in range(3):
        every.plan(obstacle, explored, goal, (60.5, 30.5), 0.0)
    assert len(calls) == 3
