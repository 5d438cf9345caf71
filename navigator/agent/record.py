"""The navigator's per-step record: what one `Navigator.act` did and what it saw, the one
surface that the evaluation (metrics, table I, table IV, figures) reads.

    action = nav.act(obs)
    rec = nav.record            # a StepRecord of this step; None after reset(goal)
    rec.mode, rec.goal_rc, rec.prediction, rec.timing_ms["distance prediction"]

The arrays in a record (`local_map`, `goal_distance_m`) are read-only views of the agent's
maps, valid until its next `act` or `reset`: they cost nothing on steps where nobody reads
them, and whoever keeps one past that copies it (the figures do).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from datagen.world.camera import Pose
from datagen.world.topdown import GridSpec
from navigator.agent.distance import Prediction

# The stages of `StepRecord.timing_ms`, table IV's rows. They do not overlap: "planning" is
# the decision's time less the prediction and the goal selection made inside it. The door
# classifier (an oracle in the evaluation) and the record itself are not timed.
TIMING_STAGES = ("semantic mapping", "distance prediction", "goal selection", "planning")

# Modes of a step, what drove its action (see Navigator._decide).
MODES = ("look around", "target", "stop", "verify", "goal", "random", "frontier", "stalled")


def read_only(a: np.ndarray) -> np.ndarray:
    """A view of `a` that cannot be written through."""
    v = a.view()
    v.flags.writeable = False
    return v


@dataclass(frozen=True, eq=False)
class StepRecord:
    """One step of the navigator, made at the end of `Navigator.act`.

    Map cells are (row, col) of the agent's 5 cm map, rows along +y of its pose frame;
    "global" cells index the 480 x 480 global map, "local" ones the 240 x 240 window that
    the model reads, whose cell (0, 0) is global cell `local_origin_rc`.
    """

    step: int  # index of this step in the episode: 0 for the first act() after reset()
    action: int  # the action returned (datagen.spec.Action: STOP, MOVE_FORWARD, TURN_*)
    mode: str  # what chose it, one of MODES
    goal_category: str  # the episode's goal category
    # The cell the agent drives to, global map: in "target" and "stop" mode the goal
    # category's trusted cell nearest to the agent, in "goal" mode the mid-term goal on
    # B_exp; None when there is none (look around, verify, the baselines' own goals).
    goal_rc: tuple[int, int] | None
    pose: Pose  # the observation's pose (metres, degrees), as act() read it
    local_map: np.ndarray  # (17, S, S) bool: the local window after this step's frame
    local_origin_rc: tuple[int, int]  # global cell of local_map[:, 0, 0]
    local_grid: GridSpec  # the local window in the pose frame (metres), for a ground-truth crop
    agent_rc: tuple[float, float]  # the agent's continuous local cell (cell centres at +0.5)
    # The latest distance prediction (all six targets, over the window it was made on);
    # None before the first one. Fresh this step when prediction_step == step.
    prediction: Prediction | None
    prediction_origin_rc: tuple[int, int]  # global cell of the prediction's window (0, 0) before any
    prediction_step: int  # the step the prediction was made at; -1 before any
    # The goal category's distance (metres) that goal selection reads, under the current
    # window: the latest prediction, smoothed (NavigatorConfig.value_smoothing_m), inf
    # where the prediction does not reach; None before the first prediction.
    goal_distance_m: np.ndarray | None
    target_distance_m: float  # planner distance (m) to the mapped goal's region, last planned; inf before
    door_prob: float  # the door classifier's output this step (0 without one)
    collisions: int  # blocked MOVE_FORWARDs in the episode so far, this step's included
    timing_ms: Mapping[str, float] = field(default_factory=dict)  # this step's wall-clock ms per TIMING_STAGES

    @property
    def fresh_prediction(self) -> bool:
        """Whether this step made the prediction (the network ran here)."""
        return self.prediction is not None and self.prediction_step == self.step

    @property
    def target_mapped(self) -> bool:
        """Whether the goal category is on the map and driven to (modes "target", "stop")."""
        return self.mode in ("target", "stop")

    @property
    def agent_global_rc(self) -> tuple[float, float]:
        """The agent's continuous global cell."""
        return (self.agent_rc[0] + self.local_origin_rc[0], self.agent_rc[1] + self.local_origin_rc[1])

    @property
    def goal_local_rc(self) -> tuple[int, int] | None:
        """`goal_rc` in the local window; None when there is none or it lies outside."""
        if self.goal_rc is None:
            return None
        r, c = self.goal_rc[0] - self.local_origin_rc[0], self.goal_rc[1] - self.local_origin_rc[1]
        n_r, n_c = self.local_map.shape[1:]
        return (r, c) if 0 <= r < n_r and 0 <= c < n_c else None


class StageClock:
    """Wall-clock time of one step per stage (TIMING_STAGES), in milliseconds."""

    def __init__(self) -> None:
        self._s = dict.fromkeys(TIMING_STAGES, 0.0)

    def add(self, stage: str, seconds: float) -> None:
        self._s[stage] += seconds

    def timed(self, stage: str) -> _Timed:
        """A context manager adding its block's time to `stage`."""
        return _Timed(self, stage)

    def get(self, stage: str) -> float:
        return self._s[stage]

    def ms(self) -> Mapping[str, float]:
        return MappingProxyType({k: 1000.0 * v for k, v in self._s.items()})


class _Timed:
    def __init__(self, clock: StageClock, stage: str):
        self.clock, self.stage = clock, stage

    def __enter__(self) -> None:
        self.t0 = time.perf_counter()

    def __exit__(self, *exc) -> None:
        self.clock.add(self.stage, time.perf_counter() - self.t0)
