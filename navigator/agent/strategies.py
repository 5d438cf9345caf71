"""Mid-term goal selection from a distance map (DESIGN.md section 3), as pure functions.

Every array is in one frame (the navigator uses the global map): `value_m` is the
predicted (or true) distance to the goal category per cell, `far` marks cells in the last,
open bin, `candidates` are the cells a goal may be put on (B_exp, not an obstacle,
reachable, not already visited as a goal), `reach_m` is the planner's distance from the
agent (inf where unreachable). The arrays may be a crop of the map: `origin_rc` is then the
map cell of their (0, 0), and `agent_rc` stays in map cells.

- PP, path planning:   argmin over candidates of reach_m + value_m
- CF, closest first:   argmin of value_m, ties (within `tie_m`) broken by reach_m
- DEF, door exploring first: CF restricted to B_d, the candidates inside the sector of
  `sector_deg` ahead of the agent, when the door probability is >= the threshold and B_d
  is not empty; CF otherwise
- far cells are never chosen (not inside a tie, not for PP's small reach, not as the kept
  previous goal); every strategy returns None when there is no candidate or every
  candidate is far: the caller then explores randomly

Hysteresis: a previous goal that is still a candidate is kept while its score is within
`keep_margin_m` of the best one, so that the agent does not swing between two almost equal
goals (each switch costs a new planner field and a turn).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

STRATEGIES = ("pp", "cf", "def")
TIE_M = 1e-3


@dataclass(frozen=True)
class GoalChoice:
    rc: tuple[int, int]
    score_m: float
    restricted_to_doors: bool = False  # DEF chose inside the sector


def sector_mask(shape: tuple[int, int], agent_rc, heading_deg: float, sector_deg: float,
                origin_rc: tuple[int, int] = (0, 0)) -> np.ndarray:
    """Cells whose centre lies within sector_deg / 2 of the heading, seen from the agent.
    Rows grow with +y, the heading is counter-clockwise from +col (+x). `origin_rc`: the
    map cell of the array's (0, 0) when it is a crop (agent_rc stays in map cells), so that
    a crop gives bit for bit the cells of the whole map's mask."""
    r0, c0 = origin_rc
    rows = np.arange(r0, r0 + shape[0], dtype=np.float32)[:, None] + 0.5 - float(agent_rc[0])
    cols = np.arange(c0, c0 + shape[1], dtype=np.float32)[None, :] + 0.5 - float(agent_rc[1])
    ang = np.degrees(np.arctan2(rows, cols))
    diff = (ang - heading_deg + 180.0) % 360.0 - 180.0
    return np.abs(diff) <= sector_deg / 2.0


def _argmin(score: np.ndarray, tie: np.ndarray | None, cand: np.ndarray, tie_m: float = TIE_M) -> tuple[tuple[int, int], float]:
    s = np.where(cand, score, np.inf)
    best = float(s.min())
    if tie is not None:
        near = cand & (s <= best + tie_m)
        i = int(np.argmin(np.where(near, tie, np.inf)))
    else:
        i = int(np.argmin(s))
    r, c = divmod(i, score.shape[1])
    return (r, c), best


def select_goal(
    strategy: str,
    value_m: np.ndarray,
    far: np.ndarray,
    candidates: np.ndarray,
    reach_m: np.ndarray,
    agent_rc=None,
    heading_deg: float = 0.0,
    door_prob: float = 0.0,
    sector_deg: float = 120.0,
    door_threshold: float = 0.5,
    previous_rc: tuple[int, int] | None = None,
    keep_margin_m: float = 0.0,
    tie_m: float = TIE_M,
    origin_rc: tuple[int, int] = (0, 0),
) -> GoalChoice | None:
    if strategy not in STRATEGIES:
        raise ValueError(f"unknown strategy {strategy!r}; expected one of {STRATEGIES}")
    shapes = {a.shape for a in (value_m, far, candidates, reach_m)}
    if len(shapes) != 1:
        raise ValueError(f"value_m, far, candidates and reach_m differ in shape: {sorted(shapes)}")
    cand = candidates & np.isfinite(reach_m) & np.isfinite(value_m)
    if not cand.any() or far[cand].all():
        return None
    # far cells are skipped: no goal, not even inside tie_m of the best one, nor as PP's
    # cheap near cell, nor as the kept previous goal
    cand = cand & ~far
    restricted = False
    if strategy == "def" and door_prob >= door_threshold:
        if agent_rc is None:
            raise ValueError("DEF needs the agent's cell")
        b_d = cand & sector_mask(cand.shape, agent_rc, heading_deg, sector_deg, origin_rc)
        if b_d.any():
            cand, restricted = b_d, True
    if strategy == "pp":
        score, tie = reach_m + value_m, None
    else:
        score, tie = value_m, reach_m
    rc, best = _argmin(score, tie, cand, tie_m)
    if previous_rc is not None and cand[previous_rc]:
        prev = float(score[previous_rc])
        if math.isfinite(prev) and prev <= best + keep_margin_m:
            return GoalChoice(tuple(previous_rc), prev, restricted)
    return GoalChoice(rc, best, restricted)
