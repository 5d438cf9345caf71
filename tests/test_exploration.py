"""Exploration baselines (datagen/explore/exploration.py): RandomExp and FrontierExp.

A kinematic point agent (the same rules as in test_planner.py) with a "mapper" that
reveals every cell within a radius of the agent as explored, with the world's obstacles
there (no occlusion: enough to test the policies, not the mapper).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from datagen.explore.exploration import (
    CLOCKWISE_CORNERS,
    ExplorationObs,
    FrontierExp,
    FrontierExpConfig,
    RandomExp,
    RandomExpConfig,
)
from datagen.explore.frontier import frontier_mask
from datagen.explore.planner import PlannerConfig
from datagen.spec import MOVE_FORWARD, STOP, TURN_LEFT, TURN_RIGHT
from datagen.world.topdown import disk_kernel

RADIUS_CELLS = 0.18 / 0.05 + 0.5


def disk_mask(shape, rc, radius):
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    return (yy + 0.5 - rc[0]) ** 2 + (xx + 0.5 - rc[1]) ** 2 <= radius**2


class RevealSim:
    def __init__(self, world: np.ndarray, rc, heading_deg: float, reveal_cells: float = 30.0, window=None) -> None:
        self.world = world
        self.blocked = cv2.dilate(world.astype(np.uint8), disk_kernel(RADIUS_CELLS), borderValue=1).astype(bool)
        self.rc = np.asarray(rc, float)
        self.heading_deg = float(heading_deg)
        self.reveal_cells = reveal_cells
        self.explored = np.zeros(world.shape, bool)
        self.obstacle = np.zeros(world.shape, bool)
        self.window = window  # (origin_rc, size) or None
        self.collided = False
        self.step_index = 0
        self.path = [tuple(self.rc)]
        self._reveal()

    def _reveal(self) -> None:
        seen = disk_mask(self.world.shape, self.rc, self.reveal_cells)
        self.explored |= seen
        self.obstacle |= seen & self.world

    def free(self, p) -> bool:
        r, c = int(math.floor(p[0])), int(math.floor(p[1]))
        h, w = self.blocked.shape
        return 0 <= r < h and 0 <= c < w and not self.blocked[r, c]

    def obs(self) -> ExplorationObs:
        origin, size = self.window or ((0, 0), None)
        return ExplorationObs(self.obstacle.copy(), self.explored.copy(), tuple(self.rc), self.heading_deg,
                              self.step_index, self.collided, origin, size)

    def step(self, action: int) -> None:
        assert action in (MOVE_FORWARD, TURN_LEFT, TURN_RIGHT), f"exploration emitted {action}"
        self.collided = False
        if action == TURN_LEFT:
            self.heading_deg += 30.0
        elif action == TURN_RIGHT:
            self.heading_deg -= 30.0
        else:
            h = math.radians(self.heading_deg)
            d = np.array([math.sin(h), math.cos(h)])
            if all(self.free(self.rc + k * d) for k in range(1, 6)):
                self.rc = self.rc + 5 * d
            else:
                self.collided = True
        self.step_index += 1
        self.path.append(tuple(self.rc))
        self._reveal()


def run(policy, sim: RevealSim, steps: int) -> list[int]:
    actions = []
    for _ in range(steps):
        a = policy.act(sim.obs())
        actions.append(a)
        sim.step(a)
    return actions


def two_rooms():
    """120 x 160 cells (6 m x 8 m): outer walls, an inner wall at col 80 with a 20-cell door."""
    world = np.zeros((120, 160), bool)
    world[[0, -1], :] = True
    world[:, [0, -1]] = True
    world[:, 79:81] = True
    world[50:70, 79:81] = False
    return world


def reachable_free(world, start_rc):
    blocked = cv2.dilate(world.astype(np.uint8), disk_kernel(RADIUS_CELLS), borderValue=1)
    n, labels = cv2.connectedComponents((blocked == 0).astype(np.uint8), connectivity=8)
    return labels == labels[int(start_rc[0]), int(start_rc[1])]


# --------------------------------------------------------------------------- RandomExp


def corner_angle(rc, origin, size):
    cy, cx = origin[0] + (size[0] - 1) / 2, origin[1] + (size[1] - 1) / 2
    return math.degrees(math.atan2(rc[0] - cy, rc[1] - cx))


def test_clockwise_corner_table():
    angles = [math.degrees(math.atan2(r - 0.5, c - 0.5)) for r, c in CLOCKWISE_CORNERS]
    steps = [(b - a + 180) % 360 - 180 for a, b in zip(angles, angles[1:] + angles[:1])]
    assert steps == [-90.0] * 4  # +row is +y: angle decreasing = clockwise from above


def test_random_exp_corners_clockwise_every_100_steps():
    """An empty, unexplored world and an agent that never moves (its forward steps are
    ignored): only the 100-step schedule changes the corner."""
    shape, origin, size = (300, 300), (30, 30), (240, 240)
    big = 10**6
    cfg = RandomExpConfig(planner=PlannerConfig(max_no_progress_steps=big, max_goal_steps=big))
    policy = RandomExp(cfg)
    policy.reset(shape, np.random.default_rng(3))
    empty = np.zeros(shape, bool)
    corners = []
    for step in range(300):
        obs = ExplorationObs(empty, empty, (150.5, 150.5), 0.0, step, False, origin, size)
        assert policy.act(obs) != STOP
        corners.append(policy.corner_rc(obs))
    for k in range(3):
        assert len(set(corners[100 * k : 100 * (k + 1)])) == 1
    assert policy.switch_steps == [100, 200]
    a = [corner_angle(corners[100 * k], origin, size) for k in range(3)]
    for x, y in zip(a, a[1:]):
        assert (y - x + 180) % 360 - 180 == pytest.approx(-90.0)
    # the corners are the window's corner cells
    assert {corners[0], corners[100], corners[200]} <= {(30, 30), (30, 269), (269, 30), (269, 269)}


def test_random_exp_switches_at_once_from_unreachable_corner():
    shape, origin, size = (300, 300), (30, 30), (240, 240)
    policy = RandomExp()
    policy.reset(shape, 0)
    policy.corner_index = 0  # (max row, min col) = cell (269, 30)
    obstacle = np.zeros(shape, bool)
    obstacle[250:, 49] = obstacle[250, :50] = True  # a closed pocket around that corner
    obs = ExplorationObs(obstacle, np.zeros(shape, bool), (150.5, 150.5), 0.0, 0, False, origin, size)
    assert policy.act(obs) != STOP
    assert policy.corner_index == 1 and policy.switch_steps == [0]


def test_random_exp_in_closed_room_keeps_moving():
    """Every corner of the window lies outside the room: the agent sweeps to the room's
    extremes instead, and never stops."""
    world = np.zeros((300, 300), bool)
    world[100, 100:201] = world[200, 100:201] = world[100:201, 100] = world[100:201, 200] = True
    sim = RevealSim(world, (150.5, 150.5), 0.0, reveal_cells=80, window=((30, 30), (240, 240)))
    policy = RandomExp()
    policy.reset(world.shape, 1)
    run(policy, sim, 200)
    path = np.array(sim.path)
    room_corners = [(105, 105), (105, 195), (195, 105), (195, 195)]
    near = [np.min(np.hypot(*(path - c).T)) < 20 for c in room_corners]
    assert sum(near) >= 2, near
    assert len(policy.switch_steps) >= 2


# --------------------------------------------------------------------------- FrontierExp


@pytest.mark.parametrize("drop_seen", [True, False])
def test_frontier_exp_explores_two_rooms(drop_seen):
    world = two_rooms()
    start = (60.5, 30.5)
    sim = RevealSim(world, start, 0.0, reveal_cells=30)
    policy = FrontierExp(FrontierExpConfig(drop_seen_goals=drop_seen))
    policy.reset(world.shape, 0)
    target = reachable_free(world, start)
    first = (sim.explored & target).sum()
    run(policy, sim, 250)
    covered = (sim.explored & target).sum() / target.sum()
    assert (sim.explored & target).sum() > 3 * first
    assert covered > 0.95, covered
    assert max(p[1] for p in sim.path) > 100  # it went through the door into room 2
    if not drop_seen:
        # goals are kept until reached: the agent gets to frontier cells, one after another
        assert len(policy.reached_goals) >= 3
        for g in policy.reached_goals:
            d = np.min(np.hypot(*(np.array(sim.path) - (g[0] + 0.5, g[1] + 0.5)).T))
            assert d * 0.05 <= policy.config.planner.stop_radius_m + 0.05


def test_frontier_exp_wanders_when_fully_explored():
    world = two_rooms()
    sim = RevealSim(world, (60.5, 30.5), 0.0, reveal_cells=400)  # sees the whole house at once
    policy = FrontierExp()
    policy.reset(world.shape, 0)
    run(policy, sim, 40)
    assert len({(round(r), round(c)) for r, c in sim.path}) > 5  # it moved about


def test_frontier_goal_is_unvisited_frontier():
    world = two_rooms()
    sim = RevealSim(world, (60.5, 30.5), 0.0, reveal_cells=30)
    policy = FrontierExp()
    policy.reset(world.shape, 0)
    policy.act(sim.obs())
    g = policy.goal_rc
    assert g is not None and frontier_mask(sim.explored, sim.obstacle)[g] and not policy.visited[g]


# --------------------------------------------------------------------------- shared


@pytest.mark.parametrize("make", [lambda: RandomExp(), lambda: FrontierExp()])
def test_policies_deterministic_under_seed(make):
    def once(seed):
        world = two_rooms()
        sim = RevealSim(world, (60.5, 30.5), 0.0, reveal_cells=30, window=((0, 0), (120, 160)))
        policy = make()
        policy.reset(world.shape, np.random.default_rng(seed))
        return run(policy, sim, 60)

    assert once(5) == once(5)


def test_random_exp_start_corner_depends_on_seed():
    starts = set()
    for seed in range(12):
        p = RandomExp()
        p.reset((50, 50), seed)
        starts.add(p.corner_index)
    assert len(starts) > 1


def test_config_validation():
    with pytest.raises(ValueError):
        RandomExpConfig(corner_period_steps=0)
    with pytest.raises(ValueError):
        FrontierExpConfig(visited_radius_m=-1)
