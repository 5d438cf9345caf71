"""The measures of an ObjectNav episode, as habitat-lab's are: each is an object with
`reset(episode)` at the start of an episode, `update(record, pose)` after every step and
`compute()` for its value, so each is tested alone and the episode loop
(navigator/eval/runner.py) only feeds them.

    success = Success(suite.success_distance_m)
    measures = (success, SPL(success))
    for m in measures: m.reset(episode)
    each step: action = nav.act(obs); obs = sim.step(action)  (not after STOP)
               for m in measures: m.update(nav.record, obs.pose)
    [m.compute() for m in measures]

`record` is the navigator's StepRecord of the step (navigator/agent/record.py: its action,
its map and prediction, its timing), `pose` the agent's true pose once the action was
carried out (the simulator's; for STOP, where it stopped). An `Episode` holds what the
world knows of the episode and the agent does not.

- Success (DESIGN.md section 2): STOP called with the ground-truth geodesic distance to
  the nearest goal object at most `success_distance_m`.
- SPL: S * l / max(l, p), l the episode's geodesic shortest path (EpisodeSpec.geodesic_m),
  p the path walked (the sum of the distances between consecutive poses); S when l = 0.
- DistanceConfusion (the paper's table I measured during navigation): the bins of fresh
  predictions against the ground truth's bins on B_exp of the local map, all six targets,
  every `every_steps` steps.
- StepTiming (table IV): the agent's milliseconds per stage, summed over the episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from datagen.explore.frontier import near_frontier_mask
from datagen.spec import STOP
from datagen.world.bins import distance_to_bins
from datagen.world.camera import Pose
from datagen.world.categories import target_index
from datagen.world.topdown import GridSpec
from navigator.agent.record import TIMING_STAGES, StepRecord
from navigator.eval.episodes import EpisodeSpec
from navigator.eval.oracles import OracleDistance


@dataclass(frozen=True, eq=False)
class Episode:
    """One episode as the world knows it: the spec, the start pose the simulator reported,
    and the ground truth that the measures read."""

    spec: EpisodeSpec
    start: Pose
    gt_m: np.ndarray  # (6, H, W) geodesic distance (m) to every instance of each target: success
    grid: GridSpec  # the house's grid, the cells of gt_m
    # (6, H, W) distance to the findable instances, what the model is trained to predict
    # (table I); None: gt_m
    target_gt_m: np.ndarray | None = None


class Success:
    """1 when the agent called STOP within `success_distance_m` (geodesic) of the nearest
    goal object, else 0. `stopped` and `final_distance_m` (at the last pose; inf where no
    goal can be reached) are kept for the episode's record."""

    def __init__(self, success_distance_m: float):
        if not success_distance_m > 0:
            raise ValueError(f"success_distance_m must be > 0, got {success_distance_m}")
        self.success_distance_m = success_distance_m

    def reset(self, episode: Episode) -> None:
        self._gt = episode.gt_m[target_index(episode.spec.goal)]
        self._grid = episode.grid
        self.stopped = False
        self._pose = episode.start

    def update(self, record: StepRecord, pose: Pose) -> None:
        if self.stopped:
            raise RuntimeError("a step after STOP: the episode has ended")
        self.stopped = record.action == STOP
        self._pose = pose

    @property
    def final_distance_m(self) -> float:
        r, c = self._grid.cell_index(np.array([self._pose.x_m, self._pose.y_m]))
        return float(self._gt[r, c])

    def compute(self) -> bool:
        return bool(self.stopped and self.final_distance_m <= self.success_distance_m)


class SPL:
    """Success weighted by path length, S * l / max(l, p); S where l is 0 (a start inside
    the success region). `path_m` is p so far."""

    def __init__(self, success: Success):
        self.success = success

    def reset(self, episode: Episode) -> None:
        self.shortest_m = float(episode.spec.geodesic_m)
        self.path_m = 0.0
        self._last = episode.start

    def update(self, record: StepRecord, pose: Pose) -> None:
        self.path_m += math.hypot(pose.x_m - self._last.x_m, pose.y_m - self._last.y_m)
        self._last = pose

    def compute(self) -> float:
        s, l_m = self.success.compute(), self.shortest_m
        return float(s * l_m / max(l_m, self.path_m) if l_m > 0 else float(s))


class DistanceConfusion:
    """(n_b, n_b) counts of (true bin, predicted bin) over the episode: on steps that made a
    prediction (`StepRecord.fresh_prediction`) and whose index is a multiple of
    `every_steps`, every B_exp cell of the local map (within `frontier_radius_m` of the
    frontier) of all six targets, the ground truth (Episode.target_gt_m, default gt_m)
    cropped under the prediction's window and binned with the prediction's partition."""

    def __init__(self, num_bins: int, every_steps: int, frontier_radius_m: float):
        if num_bins < 1 or every_steps < 1 or frontier_radius_m < 0:
            raise ValueError(f"need num_bins >= 1, every_steps >= 1, frontier_radius_m >= 0, got {num_bins}, {every_steps}, {frontier_radius_m}")
        self.num_bins, self.every_steps, self.frontier_radius_m = num_bins, every_steps, frontier_radius_m

    def reset(self, episode: Episode) -> None:
        self._gt = episode.gt_m if episode.target_gt_m is None else episode.target_gt_m
        self._grid = episode.grid
        self._oracle: OracleDistance | None = None
        self.counts = np.zeros((self.num_bins, self.num_bins), np.int64)

    def update(self, record: StepRecord, pose: Pose) -> None:
        if not record.fresh_prediction or record.step % self.every_steps:
            return
        lm, pred = record.local_map, record.prediction
        mask = near_frontier_mask(lm[1], lm[0], self.frontier_radius_m, record.local_grid.cell_size_m)
        if not mask.any() or record.local_origin_rc != record.prediction_origin_rc:
            return
        nb = self.num_bins
        if len(pred.partition_m) != nb:
            raise ValueError(f"a prediction of {len(pred.partition_m)} bins, the confusion has {nb}")
        if self._oracle is None:
            self._oracle = OracleDistance(self._gt, self._grid, lm.shape[-1])
        true = distance_to_bins(self._oracle.crop(record.local_grid), pred.partition_m)[:, mask]
        self.counts += np.bincount(true.ravel().astype(np.int64) * nb + pred.bins[:, mask].ravel(), minlength=nb * nb).reshape(nb, nb)

    def compute(self) -> np.ndarray:
        """Rows: the true bin, columns: the predicted one."""
        return self.counts.copy()


class StepTiming:
    """The agent's wall-clock milliseconds per stage (TIMING_STAGES) summed over the
    episode's steps, and the number of steps ("steps")."""

    def reset(self, episode: Episode) -> None:
        self.total_ms = dict.fromkeys(TIMING_STAGES, 0.0)
        self.steps = 0

    def update(self, record: StepRecord, pose: Pose) -> None:
        for k, v in record.timing_ms.items():
            self.total_ms[k] = self.total_ms.get(k, 0.0) + v
        self.steps += 1

    def compute(self) -> dict[str, float]:
        return {**self.total_ms, "steps": self.steps}
