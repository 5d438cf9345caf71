"""The navigator's distance map and mid-term goals (a mixin of
navigator.agent.navigator.Navigator, whose state it reads): when the distance source
predicts, where its values are kept on the global map, and the goal a strategy picks on
B_exp from them (navigator/agent/strategies.py), with the cells ruled out once reached.

Only the last prediction's window has values, unless NavigatorConfig.keep_predictions:
then each cell keeps the latest prediction of a window that held it. Cells without a value
are inf and far, so no strategy picks them.
"""

from __future__ import annotations

import math

import numpy as np

from datagen.explore.exploration import stamp_disk
from datagen.explore.frontier import near_frontier_mask
from datagen.world.categories import target_index
from navigator.agent.distance import smooth_value
from navigator.agent.strategies import select_goal


class MidTermGoals:
    """Prediction, its values on the global map and the mid-term goal choice."""

    def _prediction_step(self) -> bool:
        """Whether a prediction (and a re-choice of the mid-term goal) is due at this step:
        every `predict_every_steps` from the first step after the look-around."""
        k = self.step - self.config.look_around_turns
        return k >= 0 and k % self.config.predict_every_steps == 0

    def _predict(self) -> None:
        self._prediction_due = False
        self.prediction_step = self.step
        n = self.mapper.config.local_size_cells
        if self.prediction is not None and not self.config.keep_predictions:  # only the last window holds values
            p0, q0 = self.prediction_origin_rc
            self._value[p0 : p0 + n, q0 : q0 + n] = np.inf
            self._far[p0 : p0 + n, q0 : q0 + n] = True
        self.prediction = self.distance.predict(self.model_input(), self.mapper.local_grid)
        self.prediction_origin_rc = r0, c0 = self.mapper.local_origin_rc
        t = target_index(self.goal_category)
        value = self.prediction.target_value_m(t)
        if self.config.value_smoothing_m > 0 and self.config.strategy != "oracle":  # the Oracle stays the true distance
            value = smooth_value(value, self.config.value_smoothing_m / self.config.planner.cell_size_m)
        self._value[r0 : r0 + n, c0 : c0 + n] = value
        far = self.prediction.target_far(t)
        if self.config.far_value_m is not None:  # NavigatorConfig.far_value_m
            far = far | (value >= self.config.far_value_m)
        self._far[r0 : r0 + n, c0 : c0 + n] = far

    def _goal_distance_view(self) -> np.ndarray | None:
        """The latest distance map of the goal category (metres) under the current local
        window, inf where it has no prediction (a view); None before the first prediction."""
        if self.prediction is None:
            return None
        r0, c0 = self.mapper.local_origin_rc
        n = self.config.mapper.local_size_cells
        return self._value[r0 : r0 + n, c0 : c0 + n]

    def work_box(self, pad_cells: int = 0) -> tuple[slice, slice] | None:
        """The global map's box of explored cells grown by pad_cells (clipped to the map),
        as slices; None before anything is explored. Every mapped cell is explored (a
        frame's points all count as explored), so whole-map masks are computed on this
        box alone: the same result, at the cost of the explored area, not of the map."""
        box = self.mapper.explored_box  # = mask_bbox of the explored channel, kept by the mapper
        if box is None:
            return None
        h, w = self.checked.shape
        return (slice(max(box[0] - pad_cells, 0), min(box[1] + pad_cells + 1, h)),
                slice(max(box[2] - pad_cells, 0), min(box[3] + pad_cells + 1, w)))

    def _done(self, rc: tuple[int, int]) -> None:
        stamp_disk(self.done, (rc[0] + 0.5, rc[1] + 0.5), self.config.goal_done_radius_m / self.config.planner.cell_size_m)
        self.goal_rc = None
        self.planner.reset_goal()

    def _choose(self, obstacle: np.ndarray, explored: np.ndarray, rc, hd: float) -> None:
        with self._clock.timed("goal selection"):
            self._choose_goal(obstacle, explored, rc, hd)

    def _choose_goal(self, obstacle: np.ndarray, explored: np.ndarray, rc, hd: float) -> None:
        cfg = self.config
        # B_exp lies within the frontier radius of the explored cells: the choice is made on
        # that box (work_box), cell for cell the same as on the whole map
        sl = self.work_box(int(math.ceil(cfg.frontier_radius_m / cfg.planner.cell_size_m)) + 2)
        if sl is None:
            self.goal_rc = None
            return
        r0, c0 = sl[0].start, sl[1].start
        b_exp = near_frontier_mask(explored[sl], obstacle[sl], cfg.frontier_radius_m, cfg.planner.cell_size_m)
        cand = b_exp & ~obstacle[sl] & ~self.done[sl]
        if not cand.any():
            self.goal_rc = None
            return
        reach_map = self.planner.distance_from_agent(obstacle, explored, rc, explored_box=self.mapper.explored_box)
        reach = reach_map[sl]
        near = cfg.planner.stop_radius_m + cfg.planner.cell_size_m
        if self.goal_rc is not None and reach_map[self.goal_rc] <= near:  # reached: rule it out
            self._done(self.goal_rc)
            cand &= ~self.done[sl]
        # a goal already inside the stop radius would be "reached" at once
        cand &= reach > near
        strategy = "cf" if cfg.strategy == "oracle" else cfg.strategy
        prev = None if self.goal_rc is None else (self.goal_rc[0] - r0, self.goal_rc[1] - c0)
        if prev is not None and not (0 <= prev[0] < cand.shape[0] and 0 <= prev[1] < cand.shape[1]):
            prev = None  # outside the box: no candidate
        choice = select_goal(
            strategy, self._value[sl], self._far[sl], cand, reach, agent_rc=rc, heading_deg=hd,
            door_prob=self.door_prob, sector_deg=cfg.door_sector_deg, door_threshold=cfg.door_threshold, previous_rc=prev,
            keep_margin_m=cfg.goal_keep_margin_m, tie_m=cfg.goal_tie_m, origin_rc=(r0, c0),
        )
        new = None if choice is None else (choice.rc[0] + r0, choice.rc[1] + c0)
        if new != self.goal_rc:
            self.planner.reset_goal()
        self.goal_rc = new
