"""Frontier / B_exp masks and the FMM planner (datagen/explore/frontier.py, datagen/explore/planner.py).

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

from datagen.explore.frontier import frontier_mask, near_frontier_mask
from datagen.explore.planner import FMMPlanner, PlannerConfig
from datagen.spec import ACTION_NAMES, MOVE_FORWARD, STOP, TURN_LEFT, TURN_RIGHT, Action
from datagen.world.topdown import disk_kernel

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
    assert ACTION_NAMES == ("STOP", "MOVE_FORWARD", "TURN_LEFT", "TURN_RIGHT")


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


@pytest.mark.parametrize("edge_is_unexplored", [False, True])
def test_b_exp_on_a_mostly_unexplored_map_equals_the_whole_map_computation(edge_is_unexplored):
    """B_exp is computed on the explored cells' box only: the same cells as on the whole
    map, for a blob inside the map and one that runs off its edges."""
    rng = np.random.default_rng(4)
    h, w = 200, 300
    for centre in ((100, 150), (195, 296), (3, 2)):
        explored = np.zeros((h, w), bool)
        explored[max(centre[0] - 30, 0):centre[0] + 30, max(centre[1] - 40, 0):centre[1] + 40] = True
        explored &= rng.random((h, w)) < 0.97
        obstacle = rng.random((h, w)) < 0.05
        front = frontier_mask(explored, obstacle, edge_is_unexplored)
        dist = cv2.distanceTransform((~front).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        want = dist <= 20 + 1e-3
        got = near_frontier_mask(explored, obstacle, 1.0, 0.05, edge_is_unexplored)
        assert want.any() and not want.all()
        np.testing.assert_array_equal(got, want)


def test_b_exp_refuses_maps_of_two_shapes():
    explored = np.zeros((10, 10), bool)
    explored[3:6, 3:6] = True
    for e in (explored, np.zeros((10, 10), bool)):  # a small blob would crop both alike; an empty map returns early
        with pytest.raises(ValueError, match=r"explored \(10, 10\) and obstacle \(20, 20\) differ in shape"):
            near_frontier_mask(e, np.zeros((20, 20), bool))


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
    for step in range(40):  # noqa: B007 (read after the loop)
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
    for _step in range(400):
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


def test_collision_marks_win_over_the_trail():
    """A mark on the agent's trail blocks its cells; the square around the agent stays free."""
    planner = FMMPlanner(shape=(40, 60))
    for col in range(5, 51, 5):  # walked along row 20
        planner.marks.visit((20, col))
    empty = np.zeros((40, 60), bool)
    planner.record_collision((20.5, 30.5), 0.0)  # marks (20, 34) and (20, 35), on the trail
    dom, _ = planner.marks.domain(empty, empty, (0, 40, 0, 60), (20, 30), planner.config.obstacle_dilation_cells)
    assert not dom[20, 34] and not dom[20, 35]
    assert dom[20, 40:51].all()  # the trail beyond the marks' dilation stays free
    assert dom[18:23, 28:33].all()  # the agent's square


@pytest.mark.parametrize("coarse_above_cells", [PlannerConfig().coarse_above_cells, 1])
def test_bump_on_own_trail_is_not_repeated(coarse_above_cells):
    """Regression: the trail (always free) used to override the collision marks, so where
    the trail crossed an obstacle the map does not show, the agent kept bumping at the same
    spot, past the no-progress counter (290 collisions in 300 steps here, 97 in one data
    generation episode). Here the agent walks along row 20 to the right, a thin
    wall the map never shows then closes its way back (the same happens where the trail
    passes beside a thin obstacle that a widened mark then covers): it must bump a few
    times per spot at most, go around the wall and reach the goal. On the coarse grid too,
    where a trail cut by a mark could otherwise rejoin across it (coarse_to_fine)."""
    shape = (80, 120)
    empty = np.zeros(shape, bool)  # nothing is ever mapped
    planner = FMMPlanner(PlannerConfig(coarse_above_cells=coarse_above_cells), shape=shape)
    sim = PointSim(empty, (20.5, 10.5), 0.0)
    results, _ = drive(planner, sim, empty, empty, disk_mask(shape, (20.5, 100.5), 2), budget=100)
    assert results[-1].action == STOP and sim.rc[1] > 80  # the trail crosses cols 60-61 on row 20
    world = np.zeros(shape, bool)
    world[:56, 60:62] = True  # the gap is rows 56-79
    sim = PointSim(world, sim.rc, sim.heading_deg)
    goal = disk_mask(shape, (20.5, 10.5), 2)
    spots = {}
    for _ in range(300):
        res = planner.plan(empty, empty, goal, sim.rc, sim.heading_deg)
        if res.action == STOP:
            break
        if sim.step(res.action):
            spot = tuple(int(v) for v in np.floor(sim.rc))
            spots[spot] = spots.get(spot, 0) + 1
            planner.record_collision(sim.rc, sim.heading_deg)
    assert spots and max(spots.values()) <= 3, f"repeated bumps: {sorted(spots.items(), key=lambda kv: -kv[1])[:3]}"
    assert res.action == STOP and sim.rc[1] < 60, f"stuck at {sim.rc} after {sim.collisions} collisions"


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
    import datagen.explore.planner_fields as planner_module  # every FMM of the planner runs there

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


# --------------------------------------------------------------------------- planner speed-ups
# The coarse (10 cm) field, the exact band around a nearby goal, the cheap bookkeeping:
# they must keep the planner's decisions (reachability, STOP, the field near the goal).


def random_rooms(seed, shape=(200, 240)):
    """A map of random wall segments (1-3 cells thick), some with doors."""
    rng = np.random.default_rng(seed)
    world = np.zeros(shape, bool)
    for _ in range(10):
        r, c = int(rng.integers(0, shape[0])), int(rng.integers(0, shape[1]))
        t = int(rng.integers(1, 4))
        if rng.random() < 0.5:
            world[r : r + t, max(c - 60, 0) : c + 60] = True
        else:
            world[max(r - 60, 0) : r + 60, c : c + t] = True
    return world


def free_cell(world, rng, clear=8):
    grown = cv2.dilate(world.astype(np.uint8), disk_kernel(clear)).astype(bool)
    cells = np.argwhere(~grown)
    return tuple(int(v) for v in cells[rng.integers(len(cells))])


def test_coarse_config_validation():
    with pytest.raises(ValueError):
        PlannerConfig(coarse_above_cells=-1)
    # the default keeps the small maps of these tests on the fine grid
    assert PlannerConfig().coarse_above_cells >= 120 * 120


def fine_and_coarse_trials(seed: int, rng_seed: int, trials: int):
    """On random_rooms(seed): a planner on the fine field and one that goes coarse on every
    crop, and `trials` (agent position, single-cell goal) pairs of free cells; both
    planners are reset before each pair is yielded as (world, explored, fine, coarse, rc, goal)."""
    world = random_rooms(seed)
    rng = np.random.default_rng(rng_seed)
    explored = np.ones_like(world)
    fine = FMMPlanner(PlannerConfig(coarse_above_cells=0), shape=world.shape)
    coarse = FMMPlanner(PlannerConfig(coarse_above_cells=1), shape=world.shape)
    for _ in range(trials):
        agent, g = free_cell(world, rng), free_cell(world, rng, clear=1)
        goal = np.zeros_like(world)
        goal[g] = True
        for p in (fine, coarse):
            p.reset(world.shape)
        yield world, explored, fine, coarse, (agent[0] + 0.5, agent[1] + 0.5), goal


@pytest.mark.parametrize("seed", range(8))
def test_coarse_field_keeps_reachability_stop_and_distance(seed):
    """The coarse field (forced on every crop) against the fine one: the same reachable
    flag, the same STOP decisions with the exact distance near the goal, and a distance
    within a few percent farther away."""
    used = 0
    for world, explored, fine, coarse, rc, goal in fine_and_coarse_trials(seed, 100 + seed, 12):
        a = fine.plan(world, explored, goal, rc, 0.0)
        b = coarse.plan(world, explored, goal, rc, 0.0)
        used += bool(coarse._cached["coarse"])
        assert a.reachable == b.reachable
        assert (a.action == STOP) == (b.action == STOP)
        if not a.reachable:
            assert b.distance_m == math.inf
            continue
        if a.distance_m <= fine.config.stop_radius_m + 1.0:
            assert b.distance_m == pytest.approx(a.distance_m, abs=1e-5)  # the fine field there
        else:
            assert b.distance_m == pytest.approx(a.distance_m, rel=0.1, abs=0.15)
    assert used >= 3  # the test exercises the coarse field


@pytest.mark.parametrize("seed", range(4))
def test_exact_plan_is_the_fine_field_and_never_reuses_a_coarse_one(seed):
    """plan(exact=True), for object goals, on a planner that goes coarse on every crop: the
    fine planner's distance, short-term goal and action, and never a coarse field, neither
    computed nor reused from a non-exact plan of the same goal."""
    went_coarse = 0
    for world, explored, fine, coarse, rc, goal in fine_and_coarse_trials(seed, 200 + seed, 10):
        b = coarse.plan(world, explored, goal, rc, 0.0)  # may go coarse, and is cached
        went_coarse += bool(coarse._cached["coarse"])
        a = fine.plan(world, explored, goal, rc, 0.0)
        e = coarse.plan(world, explored, goal, rc, 0.0, exact=True)
        assert not coarse._cached["coarse"]
        assert e.reachable == a.reachable == b.reachable
        if a.reachable:
            assert e.distance_m == pytest.approx(a.distance_m, abs=1e-5)
            assert (e.action, e.short_term_goal_rc) == (a.action, a.short_term_goal_rc)
    assert went_coarse >= 2  # the non-exact plans did go coarse


@pytest.mark.parametrize("seed", range(4))
def test_coarse_distance_from_agent_reaches_the_same_cells(seed):
    world = random_rooms(seed)
    rng = np.random.default_rng(200 + seed)
    explored = np.ones_like(world)
    for _ in range(4):
        agent = free_cell(world, rng)
        rc = (agent[0] + 0.5, agent[1] + 0.5)
        a = FMMPlanner(PlannerConfig(coarse_above_cells=0), shape=world.shape).distance_from_agent(world, explored, rc)
        b = FMMPlanner(PlannerConfig(coarse_above_cells=1), shape=world.shape).distance_from_agent(world, explored, rc)
        np.testing.assert_array_equal(np.isfinite(a), np.isfinite(b))
        fin = np.isfinite(a)
        near = fin & (a <= PlannerConfig().stop_radius_m + 1.0)
        np.testing.assert_allclose(b[near], a[near], atol=1e-5)  # exact near the agent
        # within a few percent everywhere (measured: under 6 %)
        assert (np.abs(b[fin] - a[fin]) <= 0.08 * np.maximum(a[fin], 1.0)).all()


def test_coarse_field_drives_through_gap_and_stops():
    """The gap scenario at twice the scale, on the coarse field."""
    world = np.zeros((120, 200), bool)
    world[:, 96:100] = True
    world[80:112, 96:100] = False
    goal = disk_mask(world.shape, (20.5, 176.5), 2)
    planner = FMMPlanner(PlannerConfig(coarse_above_cells=1), shape=world.shape)
    sim = PointSim(world, (20.5, 20.5), 0.0)
    results, steps = drive(planner, sim, world, np.ones_like(world), goal, budget=200)
    assert results[-1].action == STOP and sim.collisions == 0
    assert math.dist(sim.rc, (20.5, 176.5)) < 0.5 / 0.05 + 3
    assert results[-1].distance_m <= planner.config.stop_radius_m
    assert not any(r.failed for r in results)


def test_goal_picked_on_distance_from_agent_is_planned_exactly(monkeypatch):
    """A goal picked on distance_from_agent (FrontierExp) is planned on a small crop
    around it (the distance bounds the field needed): the same distance and short-term
    goal as on the whole crop, for a smaller FMM."""
    import datagen.explore.planner_fields as planner_module  # every FMM of the planner runs there

    sizes = []
    real = planner_module.fmm_distance
    monkeypatch.setattr(planner_module, "fmm_distance", lambda s, *a, **k: sizes.append(s.size) or real(s, *a, **k))
    world = random_rooms(3, shape=(240, 240))
    explored = np.ones_like(world)
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(10):
        agent = free_cell(world, rng)
        rc = (agent[0] + 0.5, agent[1] + 0.5)
        hinted = FMMPlanner(PlannerConfig(coarse_above_cells=0), shape=world.shape)
        reach = hinted.distance_from_agent(world, explored, rc)
        cand = np.argwhere(np.isfinite(reach) & (reach > 0.8) & (reach < 2.0))
        if not len(cand):
            continue
        goal = np.zeros_like(world)
        goal[tuple(cand[rng.integers(len(cand))])] = True
        sizes.clear()
        a = hinted.plan(world, explored, goal, rc, 45.0)
        assert len(sizes) == 1 and sizes[0] < world.size / 3  # one FMM, on the band
        b = FMMPlanner(PlannerConfig(coarse_above_cells=0), shape=world.shape).plan(world, explored, goal, rc, 45.0)
        assert a.distance_m == pytest.approx(b.distance_m, abs=1e-5)
        assert a.short_term_goal_rc == b.short_term_goal_rc and a.action == b.action
        checked += 1
    assert checked >= 5


def test_unreachable_goal_costs_no_fmm(monkeypatch):
    import datagen.explore.planner_fields as planner_module  # every FMM of the planner runs there

    calls = []
    real = planner_module.fmm_distance
    monkeypatch.setattr(planner_module, "fmm_distance", lambda *a, **k: calls.append(1) or real(*a, **k))
    world = np.zeros((200, 200), bool)
    world[100:150, 100] = world[100:150, 149] = world[100, 100:150] = world[149, 100:150] = True
    goal = disk_mask(world.shape, (125.5, 125.5), 2)
    for coarse in (0, 1):
        planner = FMMPlanner(PlannerConfig(coarse_above_cells=coarse), shape=world.shape)
        res = planner.plan(world, np.ones_like(world), goal, (20.5, 20.5), 0.0)
        assert not res.reachable and res.action == TURN_LEFT and res.distance_m == math.inf
    assert calls == []


def test_replans_when_an_obstacle_appears_where_the_agent_now_is(monkeypatch):
    """The reuse window also follows the agent: after it walked away from where the field
    was computed, an obstacle seen next to it replans at once."""
    import datagen.explore.planner_fields as planner_module  # every FMM of the planner runs there

    calls = []
    real = planner_module.fmm_distance
    monkeypatch.setattr(planner_module, "fmm_distance", lambda *a, **k: calls.append(1) or real(*a, **k))
    shape = (120, 120)
    obstacle = np.zeros(shape, bool)
    goal = disk_mask(shape, (60.5, 110.5), 2)
    planner = FMMPlanner(PlannerConfig(replan_every_steps=8), shape=shape)
    for col in (20.5, 25.5, 30.5, 35.5, 40.5):  # walking towards the goal
        planner.plan(obstacle, np.ones(shape, bool), goal, (60.5, col), 0.0)
    assert len(calls) == 1
    seen = obstacle.copy()
    seen[66, 46] = True  # beside the agent now, far from where the field was computed
    planner.plan(seen, np.ones(shape, bool), goal, (60.5, 40.5), 0.0)
    assert len(calls) == 2


def reference_short_term_goal(planner, field, dom, a):
    """The original (clipped) short-term goal rule."""
    h, w = field.shape
    cand = planner._offs + np.array(a)
    pts = planner._rays + np.array(a)
    inside = (cand[:, 0] >= 0) & (cand[:, 0] < h) & (cand[:, 1] >= 0) & (cand[:, 1] < w)
    pin = (pts[..., 0] >= 0) & (pts[..., 0] < h) & (pts[..., 1] >= 0) & (pts[..., 1] < w)
    seen = np.where(pin, dom[np.clip(pts[..., 0], 0, h - 1), np.clip(pts[..., 1], 0, w - 1)], False).all(1)
    vals = np.where(inside, field[np.clip(cand[:, 0], 0, h - 1), np.clip(cand[:, 1], 0, w - 1)], np.inf)
    downhill = vals < field[a]
    for ok in (downhill & seen, downhill):
        if ok.any():
            i = int(np.argmin(np.where(ok, vals, np.inf)))
            return int(cand[i, 0]), int(cand[i, 1])
    return None


def test_short_term_goal_matches_the_reference():
    planner = FMMPlanner(shape=(30, 40))
    rng = np.random.default_rng(0)
    for _ in range(300):
        field = rng.random((30, 40)).astype(np.float32)
        dom = rng.random((30, 40)) < 0.8
        field[~dom & (rng.random((30, 40)) < 0.5)] = np.inf
        a = (int(rng.integers(0, 30)), int(rng.integers(0, 40)))
        assert planner._short_term_goal(field, dom, a) == reference_short_term_goal(planner, field, dom, a)


def test_crop_tracks_trail_and_collision_marks():
    planner = FMMPlanner(shape=(100, 100))
    marks = planner.marks
    rng = np.random.default_rng(1)
    rc = np.array([50.5, 50.5])
    for _ in range(60):
        rc = np.clip(rc + rng.integers(-6, 7, size=2), 0, 99.9)
        marks.visit(marks.cell(rc))
        if rng.random() < 0.3:
            planner.record_collision(tuple(rc), float(rng.uniform(0, 360)))
    drawn = planner.collision_map | marks.trail.astype(bool)
    rows, cols = np.nonzero(drawn)
    assert marks.box == (rows.min(), rows.max(), cols.min(), cols.max())
