"""SemExp's global policy in the navigator (issue 23): what the policy reads, and how its
output becomes a long-term goal. The navigator's "semexp" strategy
(navigator/agent/navigator.py) asks a `GoalPolicy` every `semexp_every_steps` (25) steps
from the end of the look-around; the planner drives to the goal in between; the goal-found
rule, the mapper and the planner are every method's.

What the policy reads (`SemExpInput`; SemExp's `global_input`, reports/2026-12-17-semexp-reading.md
section 1), each channel S x S (S = the local map's 240 cells), in [0, 1]:
- 0-3: the agent-centred window of the map (clamped inside the global map, as SemExp's local
  map): obstacle, explored, the agent's current cell (a 5 x 5 block), its past cells (the
  5 x 5 blocks of every step so far);
- 4-7: the same four channels over the 2S x 2S window centred on the local one (clamped
  inside the global map; zero outside it), max-pooled 2 x 2 to S x S. SemExp pools its
  whole 480-cell global map: on distnav's 480-cell map of the small world the two agree;
  on the larger maps of the mp3d world the window keeps SemExp's 4.8 cm -> 10 cm scale;
- 8-22: the 15 semantic channels of the local window (SemExp has 16: one spare).
Beside the maps: the heading in 5-degree bins (0..71; distnav's map is aligned with the
world, so the heading is the world heading, SemExp's the heading since the start) and the
goal category's index (0..5).

The output: two reals `a`, the goal cell (row, col) = floor(sigmoid(a) x S), capped at S - 1,
in the window the policy read (SemExp's `global_goals`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from datagen.explore.mapper import SemanticMapper
from datagen.spec import STOP, TURN_LEFT
from datagen.world.camera import Pose
from datagen.world.categories import NUM_SEMANTIC, target_index
from datagen.world.window import crop_window

NUM_ORIENTATIONS = 72
LOCATION_HALF_CELLS = 2  # SemExp's 5 x 5 block of the agent's (current and past) location
NUM_INPUT_CHANNELS = 8 + NUM_SEMANTIC


@dataclass(frozen=True)
class SemExpInput:
    """One query of the global policy: the maps (C, S, S) uint8 in {0, 1}, the heading bin,
    the goal index, and where the window lies (its (0, 0) in global map cells)."""

    maps: np.ndarray
    orientation: int
    goal: int
    origin_rc: tuple[int, int]

    def to_obs(self) -> dict[str, np.ndarray | int]:
        """As the gymnasium environment's observation (navigator/rl/env.py)."""
        return {"map": self.maps, "orientation": self.orientation, "goal": self.goal}


class GoalPolicy(Protocol):
    def __call__(self, query: SemExpInput) -> tuple[float, float]: ...  # the pre-sigmoid action


def orientation_bin(heading_deg: float) -> int:
    """The heading's 5-degree bin, 0..71."""
    return int((heading_deg % 360.0) // (360.0 / NUM_ORIENTATIONS)) % NUM_ORIENTATIONS


def window_origin(agent_cell: tuple[int, int], size: int, map_size: int) -> tuple[int, int]:
    """(row, col) of the (0, 0) of the size x size window centred on the agent's cell,
    clamped inside a map of map_size cells (the mapper's `recenter` rule)."""
    hi, half = map_size - size, size // 2
    return int(np.clip(agent_cell[0] - half, 0, hi)), int(np.clip(agent_cell[1] - half, 0, hi))


def stamp_location(mask: np.ndarray, cell: tuple[int, int], half: int = LOCATION_HALF_CELLS) -> None:
    """Set the (2 half + 1)^2 block around `cell`, clipped to the mask."""
    h, w = mask.shape
    r, c = cell
    mask[max(r - half, 0): min(r + half + 1, h), max(c - half, 0): min(c + half + 1, w)] = True


def semexp_input(mapper: SemanticMapper, visited: np.ndarray, pose: Pose, goal_index: int) -> SemExpInput:
    """The policy's input at `pose` (see the module docstring); `visited` is the global
    map's mask of past locations (5 x 5 blocks, this step's included)."""
    g = mapper.global_map
    n, big = mapper.config.local_size_cells, g.shape[-1]
    cell = mapper.agent_cell(pose)
    r0, c0 = window_origin(cell, n, big)
    here = np.zeros(g.shape[1:], bool)
    stamp_location(here, cell)
    four = np.stack([g[0], g[1], here, visited])  # obstacle, explored, current, past
    maps = np.empty((NUM_INPUT_CHANNELS, n, n), np.uint8)
    maps[0:4] = four[:, r0: r0 + n, c0: c0 + n]
    # the 2n window centred on the local window, clamped inside the map when the map is larger
    R0, C0 = r0 + n // 2 - n, c0 + n // 2 - n
    if big >= 2 * n:
        R0, C0 = int(np.clip(R0, 0, big - 2 * n)), int(np.clip(C0, 0, big - 2 * n))
    wide = crop_window(four, (R0, C0), 2 * n)
    maps[4:8] = wide.reshape(4, n, 2, n, 2).max(axis=(2, 4))
    maps[8:] = g[2:, r0: r0 + n, c0: c0 + n]
    return SemExpInput(maps, orientation_bin(pose.heading_deg), int(goal_index), (r0, c0))


def goal_cell(action, size: int) -> tuple[int, int]:
    """The local-window cell of a pre-sigmoid action (a0, a1): floor(sigmoid(a) x size),
    capped at size - 1 (SemExp: row a0, column a1)."""
    a = np.asarray(action, np.float64).reshape(2)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"SemExp action {a.tolist()} is not finite")
    s = 1.0 / (1.0 + np.exp(-a))
    r, c = np.minimum((s * size).astype(np.int64), size - 1)
    return int(r), int(c)


def nearest_reachable(reach_m: np.ndarray, goal_rc, agent_rc, min_m: float) -> tuple[int, int] | None:
    """The cell of `reach_m` (the planner's distance from the agent, inf where it cannot go)
    farther than min_m from the agent and nearest to `goal_rc` in a straight line, when
    it is nearer to the goal than the agent is; else None."""
    cells = np.argwhere(np.isfinite(reach_m) & (reach_m > min_m))
    if not len(cells):
        return None
    g = np.asarray(goal_rc, np.float64)
    d2 = ((cells - g) ** 2).sum(axis=1)
    best = cells[np.argmin(d2)]
    if d2.min() >= ((np.asarray(agent_rc, np.float64) - g) ** 2).sum():
        return None
    return int(best[0]), int(best[1])


class NetGoalPolicy:
    """A SemExpNet (model/semexp_net.py) as a GoalPolicy, deterministic: the Gaussian's
    mean, as stable-baselines3's `predict(deterministic=True)`."""

    def __init__(self, net, name: str = "SemExp policy"):
        import torch

        self.net, self.name, self._torch = net.eval(), name, torch

    def __call__(self, query: SemExpInput) -> tuple[float, float]:
        torch = self._torch
        with torch.inference_mode():
            mean, _ = self.net(torch.from_numpy(query.maps)[None], torch.tensor([query.orientation]),
                               torch.tensor([query.goal]))
        return float(mean[0, 0]), float(mean[0, 1])


class LearnedGoalPolicy(NetGoalPolicy):
    """The policy of a `distnav train-semexp` export (model/semexp_net.py)."""

    def __init__(self, folder: str, device: str = "cpu"):
        from model.semexp_net import load_semexp_export

        net, self.doc = load_semexp_export(folder, device)
        super().__init__(net, f"SemExp policy ({folder})")


class SemExpDriving:
    """The navigator's "semexp" strategy (a mixin of navigator.agent.navigator.Navigator,
    whose state it reads): when the policy is asked, what it reads, its goal, and driving
    there."""

    def _semexp_step(self) -> bool:
        """Whether the global policy is asked at this step: every semexp_every_steps from
        the first step after the look-around (SemExp: every 25 steps)."""
        k = self.step - self.config.look_around_turns
        return k >= 0 and k % self.config.semexp_every_steps == 0

    def semexp_query(self) -> SemExpInput:
        """What the global policy reads now (after observe())."""
        if self._observed is None:
            raise RuntimeError("semexp_query() reads the map of an observed frame: call it between observe() and decide()")
        return semexp_input(self.mapper, self.visited, self._observed, target_index(self.goal_category))

    def set_long_term_goal(self, action, query: SemExpInput | None = None) -> tuple[int, int]:
        """The policy's pre-sigmoid action as the long-term goal, in the window of `query`
        (default: the query of this step); returns the goal's global map cell."""
        query = query or self.semexp_query()
        n = query.maps.shape[-1]
        r, c = goal_cell(action, n)
        self.long_term_goal_rc = (r + query.origin_rc[0], c + query.origin_rc[1])
        self._goal_substituted = False  # see _semexp_act
        self.long_term_goal_due = False
        self.planner.reset_goal()
        return self.long_term_goal_rc

    def _semexp_act(self, obstacle: np.ndarray, explored: np.ndarray, rc, hd: float) -> int:
        """Towards SemExp's long-term goal. A goal the planner cannot reach (in or behind
        an obstacle, or beyond the planning domain) gives way, once, to the reachable cell
        nearest to it (SemExp's planner, too, descends its field as near to the goal as the
        free space lets it). Once the goal is reached, or nothing brings the agent nearer,
        turn in place until the policy's next goal (SemExp's agent has nothing better to do)."""
        self.mode = "semexp"
        for _ in range(2):
            if self.long_term_goal_rc is None:
                break
            goal = np.zeros_like(obstacle)
            goal[self.long_term_goal_rc] = True
            res = self.planner.plan(obstacle, explored, goal, rc, hd, explored_box=self.mapper.explored_box)
            if res.reachable and not res.failed and res.action != STOP:
                return res.action
            self.planner.reset_goal()
            reached = res.reachable and res.action == STOP
            self.long_term_goal_rc = None if reached or self._goal_substituted else self._nearest_reachable(obstacle, explored, rc)
            self._goal_substituted = True
        self.long_term_goal_rc = None
        self.mode = "semexp wait"
        return TURN_LEFT

    def _nearest_reachable(self, obstacle: np.ndarray, explored: np.ndarray, rc) -> tuple[int, int] | None:
        reach = self.planner.distance_from_agent(obstacle, explored, rc, explored_box=self.mapper.explored_box)
        return nearest_reachable(reach, self.long_term_goal_rc, rc, self.config.planner.stop_radius_m + self.config.planner.cell_size_m)
