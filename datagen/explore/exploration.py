"""Exploration baselines of DESIGN.md section 3, behind a habitat-like interface.

- RandomExp: the goal is a corner of the local map window, switched clockwise every 100
  steps, and at once when the corner is reached, unreachable, or its planner reports no
  progress. Once the house's walls close every corner off, the goal is the reachable cell
  nearest the corner (Euclidean): the agent still sweeps towards the window's extremes.
- FrontierExp: the nearest (by FMM distance from the agent) traversable frontier cell not
  yet visited (within visited_radius_m of where the agent has been), replanned when
  reached, failed, or (by default) no longer a frontier because it has been seen.

Both policies: `reset(map_shape, rng)` then `act(obs) -> action` once per step. They never
return STOP (data generation runs them for a fixed number of steps) and draw randomness
only from the Generator given to reset. "Clockwise" is as seen from above with +y (+row)
pointing up: (max row, min col) -> (max row, max col) -> (min row, max col) -> (min row,
min col), i.e. the corners' angle about the window centre decreases.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from datagen.explore.frontier import frontier_mask
from datagen.explore.planner import FMMPlanner, PlannerConfig
from datagen.spec import MOVE_FORWARD, STOP, TURN_LEFT

# Corner i as (row side, col side) of the window, 1 = the max end; clockwise from above.
CLOCKWISE_CORNERS = ((1, 0), (1, 1), (0, 1), (0, 0))


@dataclass(frozen=True)
class ExplorationObs:
    """What an exploration policy sees each step. Maps are (H, W) bool in the frame the
    agent plans in (normally the global map); the local window is where corners are."""

    obstacle: np.ndarray
    explored: np.ndarray
    agent_rc: tuple[float, float]  # continuous (row, col), cell centres at +0.5
    heading_deg: float  # counter-clockwise from +col (+x)
    step: int  # index of this step in the episode, 0 first
    collided: bool = False  # the previous MOVE_FORWARD did not move the agent
    window_origin_rc: tuple[int, int] = (0, 0)  # local window's first cell in the map
    window_size_cells: tuple[int, int] | None = None  # None: the whole map
    # mask_bbox(explored) (r0, r1, c0, c1), when the caller keeps it (SemanticMapper.explored_box):
    # the planner then skips a pass over the map; None: the planner computes it
    explored_box: tuple[int, int, int, int] | None = None


class ExplorationPolicy(Protocol):
    def reset(self, map_shape: tuple[int, int], rng: np.random.Generator | int) -> None: ...

    def act(self, obs: ExplorationObs) -> int: ...


@dataclass(frozen=True)
class RandomExpConfig:
    corner_period_steps: int = 100
    planner: PlannerConfig = field(default_factory=PlannerConfig)

    def __post_init__(self) -> None:
        if self.corner_period_steps < 1:
            raise ValueError(f"corner_period_steps must be >= 1, got {self.corner_period_steps}")


@dataclass(frozen=True)
class FrontierExpConfig:
    visited_radius_m: float = 0.5  # a frontier this close to the agent's past path is done
    drop_seen_goals: bool = True  # replan once the goal cell stops being a frontier
    wander_min_distance_m: float = 1.0  # with no frontier left: a random cell at least this far
    planner: PlannerConfig = field(default_factory=PlannerConfig)

    def __post_init__(self) -> None:
        if self.visited_radius_m < 0 or self.wander_min_distance_m < 0:
            raise ValueError("visited_radius_m and wander_min_distance_m must be >= 0")


def _as_rng(rng: np.random.Generator | int) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def stamp_disk(mask: np.ndarray, rc, radius_cells: float) -> None:
    """Set the cells whose centre lies within radius_cells of the point rc."""
    h, w = mask.shape
    r = int(math.ceil(radius_cells)) + 1
    r0, r1 = max(int(rc[0]) - r, 0), min(int(rc[0]) + r + 1, h)
    c0, c1 = max(int(rc[1]) - r, 0), min(int(rc[1]) + r + 1, w)
    if r0 >= r1 or c0 >= c1:
        return
    yy, xx = np.mgrid[r0:r1, c0:c1]
    mask[r0:r1, c0:c1] |= (yy + 0.5 - rc[0]) ** 2 + (xx + 0.5 - rc[1]) ** 2 <= radius_cells**2


class _PlannerPolicy:
    """The shared part: the planner, collision bookkeeping, the never-STOP guarantee."""

    def __init__(self, planner_config: PlannerConfig) -> None:
        self.planner = FMMPlanner(planner_config)
        self.rng = np.random.default_rng(0)
        self.map_shape = (1, 1)

    def reset(self, map_shape: tuple[int, int], rng: np.random.Generator | int) -> None:
        self.map_shape = (int(map_shape[0]), int(map_shape[1]))
        self.rng = _as_rng(rng)
        self.planner.reset(self.map_shape)
        self._last_action: int | None = None

    def act(self, obs: ExplorationObs) -> int:
        # Only a blocked forward step is a collision; the flag after a turn is meaningless.
        if obs.collided and self._last_action in (None, MOVE_FORWARD):
            self.planner.record_collision(obs.agent_rc, obs.heading_deg)
        action = self._act(obs)
        self._last_action = TURN_LEFT if action == STOP else action
        return self._last_action

    def _act(self, obs: ExplorationObs) -> int:
        raise NotImplementedError

    def _plan(self, obs: ExplorationObs, goal: np.ndarray):
        return self.planner.plan(obs.obstacle, obs.explored, goal, obs.agent_rc, obs.heading_deg, explored_box=obs.explored_box)


class RandomExp(_PlannerPolicy):
    def __init__(self, config: RandomExpConfig | None = None) -> None:
        self.config = config or RandomExpConfig()
        super().__init__(self.config.planner)
        self.corner_index = 0

    def reset(self, map_shape: tuple[int, int], rng: np.random.Generator | int) -> None:
        super().reset(map_shape, rng)
        self.corner_index = int(self.rng.integers(4))  # where the sweep starts is random
        self._corner_since: int | None = None
        self._projected: np.ndarray | None = None  # stand-in goal for an unreachable corner
        self.switch_steps: list[int] = []  # steps at which the corner changed (for callers' logs)

    def corner_rc(self, obs: ExplorationObs, index: int | None = None) -> tuple[int, int]:
        """The map cell at corner `index` (default: the current one) of the local window."""
        h, w = obs.window_size_cells or self.map_shape
        sr, sc = CLOCKWISE_CORNERS[self.corner_index if index is None else index]
        r = min(max(obs.window_origin_rc[0] + sr * (h - 1), 0), self.map_shape[0] - 1)
        c = min(max(obs.window_origin_rc[1] + sc * (w - 1), 0), self.map_shape[1] - 1)
        return r, c

    def switch_corner(self, step: int) -> None:
        """Head for the next corner clockwise from `step` on (a caller that drives with
        this policy now and then, e.g. the navigator when its exploring stalls)."""
        self._advance(step)

    def _advance(self, step: int, to: int | None = None) -> None:
        self.corner_index = (self.corner_index + 1) % 4 if to is None else to
        self._corner_since = step
        self._projected = None
        self.switch_steps.append(step)
        self.planner.reset_goal()

    def _goal(self, obs: ExplorationObs) -> np.ndarray:
        if self._projected is not None:
            return self._projected
        g = np.zeros(self.map_shape, dtype=bool)
        g[self.corner_rc(obs)] = True
        return g

    def _choose(self, obs: ExplorationObs) -> None:
        """After the current corner failed: the next reachable corner clockwise, else the
        reachable cell nearest the current corner (one FMM from the agent for all four)."""
        reach = self.planner.distance_from_agent(obs.obstacle, obs.explored, obs.agent_rc, explored_box=obs.explored_box)
        for k in range(1, 4):
            i = (self.corner_index + k) % 4
            if np.isfinite(reach[self.corner_rc(obs, i)]):
                self._advance(obs.step, to=i)
                return
        self._advance(obs.step)
        rows, cols = np.nonzero(np.isfinite(reach))
        cr, cc = self.corner_rc(obs)
        d2 = (rows - cr) ** 2 + (cols - cc) ** 2
        near = d2 <= d2.min() + 2  # a small patch, not a single cell: ties along a wall
        self._projected = np.zeros(self.map_shape, dtype=bool)
        self._projected[rows[near], cols[near]] = True

    def _act(self, obs: ExplorationObs) -> int:
        if self._corner_since is None:
            self._corner_since = obs.step
        if obs.step - self._corner_since >= self.config.corner_period_steps:
            self._advance(obs.step)
        for _ in range(2):  # the current goal, then at most one re-choice per step
            res = self._plan(obs, self._goal(obs))
            if res.reachable and not res.failed and res.action != STOP:
                return res.action
            self._choose(obs)
        return TURN_LEFT  # nothing usable this step; the next step tries the next corner


class FrontierExp(_PlannerPolicy):
    def __init__(self, config: FrontierExpConfig | None = None) -> None:
        self.config = config or FrontierExpConfig()
        super().__init__(self.config.planner)

    def reset(self, map_shape: tuple[int, int], rng: np.random.Generator | int) -> None:
        super().reset(map_shape, rng)
        self.visited = np.zeros(self.map_shape, dtype=bool)
        self.goal_rc: tuple[int, int] | None = None
        self._wandering = False  # the goal is a random cell, not a frontier
        self.reached_goals: list[tuple[int, int]] = []
        self.failed_goals: list[tuple[int, int]] = []

    def visit(self, agent_rc) -> None:
        """Mark the agent's position as visited (done by act; a caller that drives with this
        policy now and then calls it on the other steps, so that the whole path counts)."""
        stamp_disk(self.visited, agent_rc, self._visited_radius_cells)

    def drop_goal(self) -> None:
        """Forget the current goal: the next act selects a new one."""
        self.goal_rc = None
        self.planner.reset_goal()

    @property
    def _visited_radius_cells(self) -> float:
        return self.config.visited_radius_m / self.config.planner.cell_size_m

    def _select(self, obs: ExplorationObs, front: np.ndarray) -> tuple[int, int] | None:
        """Nearest unvisited frontier cell by FMM distance; under the fallback dilation if
        the full one reaches none; a random far reachable cell once nothing is left (then
        _wandering is set, so the goal is kept although it is no frontier)."""
        cfg = self.config
        # a goal already inside the stop radius would be "reached" before a single step
        min_m = cfg.planner.stop_radius_m + cfg.planner.cell_size_m
        cand = front & ~self.visited
        self._wandering = False
        reach = None
        for relaxed in (False, True):
            reach = self.planner.distance_from_agent(obs.obstacle, obs.explored, obs.agent_rc, relaxed, explored_box=obs.explored_box)
            ok = cand & np.isfinite(reach) & (reach > min_m)
            if ok.any():
                i = int(np.argmin(np.where(ok, reach, np.inf)))
                return divmod(i, self.map_shape[1])
        far = np.flatnonzero(np.isfinite(reach) & (reach >= max(cfg.wander_min_distance_m, min_m)))
        if far.size == 0:
            return None
        self._wandering = True
        return divmod(int(self.rng.choice(far)), self.map_shape[1])

    def _act(self, obs: ExplorationObs) -> int:
        self.visit(obs.agent_rc)
        front = frontier_mask(obs.explored, obs.obstacle)
        if self.goal_rc is not None and self.config.drop_seen_goals and not self._wandering and not front[self.goal_rc]:
            self.goal_rc = None
        for _ in range(2):  # the current goal, then at most one new one per step
            if self.goal_rc is None:
                self.goal_rc = self._select(obs, front)
                self.planner.reset_goal()
                if self.goal_rc is None:
                    return TURN_LEFT
            goal = np.zeros(self.map_shape, dtype=bool)
            goal[self.goal_rc] = True
            res = self._plan(obs, goal)
            if res.reachable and not res.failed and res.action != STOP:
                return res.action
            if res.action == STOP:
                self.reached_goals.append(self.goal_rc)
            else:  # never pick a failed goal again
                self.failed_goals.append(self.goal_rc)
                stamp_disk(self.visited, (self.goal_rc[0] + 0.5, self.goal_rc[1] + 0.5), self._visited_radius_cells)
            self.goal_rc = None
        return TURN_LEFT
