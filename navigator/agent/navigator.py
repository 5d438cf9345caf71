"""The navigator: a trained distance model (or the ground truth, or nothing) driving an
agent to an object of a goal category.

    nav = Navigator.from_export("data/exports/mp3d", strategy="cf")
    nav.reset("chair")
    while True:
        action = nav.act(obs)       # obs: depth, semantic labels or masks, RGB, pose
        step = nav.record           # what this step did and saw (navigator/agent/record.py)
        if action == STOP: break
        obs = robot.step(action)

`reset(goal_category)` and `act(observation)` are the whole interface; `record`, the
StepRecord of the last act() (None after reset), is what an evaluator or a figure reads:
mode, goal, the latest prediction and where and when it was made, timing per stage.

Each step: the mapper adds the frame to the 17-channel map; the distance model re-predicts
the local map every `predict_every_steps` (default every step) from the end of the
look-around on (the turns in place need no prediction); once the goal category is
on the map (at least `min_target_cells` cells) its cells, with the low obstacle it stands
on (see `goal_region`), become the goal, planned on the exact fine field, and STOP is
returned when the planner distance to them is within the planner's stop radius (0.5 m,
half the 1 m success distance), or when a forward step taken within 0.8 m of them was
blocked (`blocked_stop_radius_m`); a
goal-category piece that one frame showed but the votes do not trust yet is first driven
to, to look again (`verify_sightings`); otherwise the strategy puts a mid-term goal on B_exp (see
navigator/agent/strategies.py), falling back to RandomExp when every candidate is far (and to
FrontierExp for 50 steps when the explored area stops growing, see navigator/agent/stall.py),
and the FMM planner acts. Strategies: "pp", "cf", "def" (with a door classifier, see doors.py),
"oracle" (CF on the ground-truth distance: give an OracleDistance), and the baselines
"random" (RandomExp) and "frontier" (FrontierExp), which go for the target the same way.

An observation (navigator/agent/observation.py, checked there) is an object or Mapping
with `depth_m` (H, W) float metres (0 = no return), `semantic` labels or masks, `rgb` or
None, and `pose` (x_m, y_m, heading_deg) in any fixed frame (odometry integrated from the
start will do; the map is aligned with its axes) that stays inside the global map.
Collisions are inferred: a MOVE_FORWARD that moved less than `collision_min_move_m`.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from datagen.explore.exploration import ExplorationObs, FrontierExp, RandomExp
from datagen.explore.mapper import EXPLORED, OBSTACLE, SemanticMapper
from datagen.explore.planner import FMMPlanner
from datagen.spec import MOVE_FORWARD, STOP, TURN_LEFT
from datagen.world.camera import Pose
from datagen.world.categories import NUM_SEMANTIC, TARGET_CATEGORIES, target_index
from navigator.agent.compat import check_export_fits
from navigator.agent.config import DISTANCE_STRATEGIES, NavigatorConfig
from navigator.agent.distance import DistanceSource, ModelDistance, Prediction
from navigator.agent.doors import DoorClassifier
from navigator.agent.map_override import MapOverride
from navigator.agent.midterm import MidTermGoals
from navigator.agent.observation import check_pose_in_map, parse_observation
from navigator.agent.record import StageClock, StepRecord, read_only
from navigator.agent.semexp import GoalPolicy, SemExpDriving, stamp_location
from navigator.agent.stall import StallMonitor
from navigator.agent.targets import (
    add_votes,
    big_pieces,
    nearest_cell,
    nearest_cell_m,
    plurality,
    support_region,
    trusted_cells,
)


class Navigator(SemExpDriving, MidTermGoals):
    def __init__(self, config: NavigatorConfig | None = None, distance: DistanceSource | None = None, door_classifier: DoorClassifier | None = None,
                 map_override: MapOverride | None = None, goal_policy: GoalPolicy | None = None):
        self.config = cfg = config or NavigatorConfig()
        if cfg.strategy in DISTANCE_STRATEGIES and distance is None:
            raise ValueError(f"strategy {cfg.strategy!r} needs a distance source (an export, or the ground truth for 'oracle')")
        if cfg.strategy == "def" and door_classifier is None:
            raise ValueError("strategy 'def' needs a door classifier (navigator.agent.doors)")
        self.distance, self.door_classifier = distance, door_classifier
        # strategy "semexp": asked for a long-term goal every semexp_every_steps; None: the
        # caller gives each one (set_long_term_goal, as the training environment does)
        self.goal_policy = goal_policy
        self.map_override = map_override  # the paper's -GT: the true map in the explored area
        # with the true map, every mapped category cell is the truth: no votes decide them
        self.map_is_truth = map_override is not None
        self.mapper = SemanticMapper(cfg.mapper)
        self.planner = FMMPlanner(cfg.planner)
        self.random = RandomExp(cfg.random)
        self.frontier = FrontierExp(cfg.frontier)
        self.stall = StallMonitor(cfg.stall, cfg.planner.cell_size_m)
        self.goal_category: str | None = None

    @classmethod
    def from_export(cls, folder: str | Path, strategy: str | None = None, config: NavigatorConfig | None = None,
                    door_classifier: DoorClassifier | None = None, device: str = "cpu", bf16: bool | None = None) -> Navigator:
        """A navigator driven by an export; `strategy` overrides the config's (default "cf")."""
        cfg = config or NavigatorConfig()
        if strategy is not None and strategy != cfg.strategy:
            cfg = replace(cfg, strategy=strategy)
        src = ModelDistance.from_export(folder, device=device, bf16=bf16, bin_value=cfg.bin_value, far_min_prob=cfg.far_min_prob)
        check_export_fits(src.config, cfg.mapper, folder)  # map and camera as the navigator's
        return cls(cfg, src, door_classifier)

    # -- episode --------------------------------------------------------------------------
    def reset(self, goal_category: str) -> None:
        if goal_category not in TARGET_CATEGORIES:
            raise ValueError(f"unknown goal category {goal_category!r}; expected one of {list(TARGET_CATEGORIES)}")
        self.goal_category = goal_category
        self.goal_channel = 2 + target_index(goal_category)
        self.step = 0
        self._last_action: int | None = None
        self._bumped = False  # the last MOVE_FORWARD did not move the agent
        self.target_distance_m = math.inf  # planner distance to the mapped goal's region, last planned
        self._last_pose: Pose | None = None
        self.prediction: Prediction | None = None
        self.prediction_origin_rc = (0, 0)
        self.prediction_step = -1  # the step of the latest prediction
        self._prediction_due = False
        self.goal_rc: tuple[int, int] | None = None  # mid-term goal (global map cell)
        self.mode = "start"
        self.door_prob = 0.0
        self.collisions = 0
        self._record: StepRecord | None = None
        self._clock = StageClock()
        self._observed: Pose | None = None  # the pose of a frame observe() took in, until decide()
        self.long_term_goal_due = False  # SemExp: the global policy is asked at this step
        self.long_term_goal_rc: tuple[int, int] | None = None  # SemExp: its goal (global map cell)
        self._goal_substituted = False
        self.fallback_until_step = -1  # the random fallback holds up to this step (fallback_hold_steps)

    def _start(self, pose: Pose) -> None:
        cfg = self.config
        self.mapper.reset(pose)
        shape = self.mapper.global_map.shape[1:]
        self.planner.reset(shape)
        rng = np.random.default_rng([cfg.seed, target_index(self.goal_category)])
        self.random.reset(shape, rng)
        self.frontier.reset(shape, rng)
        self.stall.reset()
        self.done = np.zeros(shape, bool)  # mid-term goals reached or failed
        self.ignored = np.zeros(shape, bool)  # goal-category cells that could not be reached
        self.checked = np.zeros(shape, bool)  # sightings reached or unreachable without being confirmed
        self.votes = np.zeros((NUM_SEMANTIC, *shape), np.uint16)  # frames that saw category k here
        self.band_votes = np.zeros(shape, np.uint16)  # frames with any band point here
        self._value = np.full(shape, np.inf, np.float32)
        self._far = np.ones(shape, bool)
        self.visited = np.zeros(shape, bool)  # SemExp's past locations (5 x 5 blocks), strategy "semexp"

    def act(self, obs) -> int:
        """The action for this observation (see the module docstring); `record` then
        describes the step. The same as observe(obs) then decide()."""
        self.observe(obs)
        return self.decide()

    def observe(self, obs) -> None:
        """The first half of act(): the frame into the map. A caller that feeds SemExp's
        long-term goals itself (navigator/rl/env.py) reads `long_term_goal_due` here, gives
        the goal with set_long_term_goal(), then calls decide()."""
        if self.goal_category is None:
            raise RuntimeError("call reset(goal_category) before act()")
        if self._observed is not None:
            raise RuntimeError("observe() twice without decide()")
        cfg = self.config
        depth, labels, rgb, pose = parse_observation(obs, cfg.mapper.camera, cfg.observation)
        if self._last_pose is not None:  # the first pose centres the map
            check_pose_in_map(pose, self.mapper)  # before anything is updated
        self._bumped = False
        if self._last_pose is None:
            self._start(pose)
        elif self._last_action == MOVE_FORWARD:
            moved = math.hypot(pose.x_m - self._last_pose.x_m, pose.y_m - self._last_pose.y_m)
            if moved < cfg.collision_min_move_m:
                self._bumped = True
                self.collisions += 1
                rc = self.mapper.agent_rc(pose)
                for p in (self.planner, self.random.planner, self.frontier.planner):
                    p.record_collision(rc, pose.heading_deg)
        self._clock = clock = StageClock()
        with clock.timed("semantic mapping"):
            self.mapper.update(depth, labels, pose)
            if self.map_override is not None:
                self.map_override(self.mapper)
            self._vote(labels)
        if cfg.strategy == "semexp":
            stamp_location(self.visited, self.mapper.agent_cell(pose))
            self.long_term_goal_due = self._semexp_step()
        if self.door_classifier is not None:
            self.door_prob = float(self.door_classifier(rgb, depth, pose))
        if self.distance is not None and self._prediction_step():
            self._prediction_due = True  # made where a goal is chosen (see _decide)
        self._observed = pose

    def decide(self) -> int:
        """The second half of act(): the action for the frame observe() took in."""
        pose = self._observed
        if pose is None:
            raise RuntimeError("decide() needs an observe() first")
        clock = self._clock
        if self.long_term_goal_due and self.goal_policy is not None:
            with clock.timed("goal selection"):
                self.set_long_term_goal(self.goal_policy(self.semexp_query()))
        if self.long_term_goal_due:
            raise RuntimeError(f"step {self.step}: SemExp's long-term goal is due: give a goal_policy, or call "
                               "set_long_term_goal() between observe() and decide()")
        t0 = time.perf_counter()
        action = self._decide(pose)
        clock.add("planning", time.perf_counter() - t0 - clock.get("distance prediction") - clock.get("goal selection"))
        self._record = self._make_record(action, pose)
        self.step += 1
        self._last_action, self._last_pose = action, pose
        self._observed = None
        return action

    @property
    def record(self) -> StepRecord | None:
        """The StepRecord of the last act() (navigator/agent/record.py); None after reset()."""
        return self._record

    def _make_record(self, action: int, pose: Pose) -> StepRecord:
        """This step's StepRecord, after the decision (the step not counted yet)."""
        origin = self.mapper.local_origin_rc
        agent = self.mapper.agent_local_rc(pose)
        goal = self.goal_rc
        if self.mode in ("target", "stop"):  # the goal category's cell nearest to the agent
            goal = nearest_cell(self._target, (agent[0] + origin[0], agent[1] + origin[1]))
        dist = self._goal_distance_view()
        return StepRecord(
            step=self.step, action=action, mode=self.mode, goal_category=self.goal_category, goal_rc=goal, pose=pose,
            local_map=read_only(self.mapper.local_map), local_origin_rc=origin, local_grid=self.mapper.local_grid,
            agent_rc=(float(agent[0]), float(agent[1])), prediction=self.prediction,
            prediction_origin_rc=self.prediction_origin_rc, prediction_step=self.prediction_step,
            goal_distance_m=None if dist is None else read_only(dist), target_distance_m=self.target_distance_m,
            door_prob=self.door_prob, collisions=self.collisions, timing_ms=self._clock.ms(),
        )

    # -- internals ------------------------------------------------------------------------
    def _vote(self, labels: np.ndarray) -> None:
        """Count this frame into the votes (navigator.agent.targets.add_votes)."""
        add_votes(self.votes, self.band_votes, labels, *self.mapper.last_band)

    def trusted(self, votes: np.ndarray, band: np.ndarray) -> np.ndarray:
        """Which mapped category cells the votes support (see NavigatorConfig)."""
        return trusted_cells(votes, band, self.config.target_min_votes, self.config.target_min_vote_fraction)

    def model_input(self) -> np.ndarray:
        """The local map with only the trusted category cells: the model was trained on
        maps of ground-truth semantics, and one frame's confusion should not move it."""
        m = self.mapper.local_map.copy()
        if self.map_is_truth:
            return m
        r0, c0 = self.mapper.local_origin_rc
        n = m.shape[-1]
        m[2:] &= self.trusted(self.votes[:, r0 : r0 + n, c0 : c0 + n], self.band_votes[r0 : r0 + n, c0 : c0 + n])
        return m

    def target_mask(self) -> np.ndarray:
        """The trusted goal-category cells (see NavigatorConfig), minus unreachable ones."""
        out = np.zeros(self.checked.shape, bool)
        sl = self.work_box()
        if sl is None:
            return out
        m = self.mapper.global_map[self.goal_channel][sl] & ~self.ignored[sl]
        if not m.any():
            return out
        if self.map_is_truth:  # the true map's goal cells, every one
            out[sl] = m
            return out
        # the votes are read on the mapped cells only (a few hundred of the map's)
        k = self.goal_channel - 2
        m[m] = self.trusted(self.votes[k][sl][m], self.band_votes[sl][m])
        if self.config.target_plurality and m.any():
            m[m] = plurality(self.votes[:, sl[0], sl[1]][:, m], k)
        out[sl] = big_pieces(m, self.config.min_target_cells)
        return out

    def sighting_mask(self) -> np.ndarray:
        """Goal-category cells to verify (see NavigatorConfig.verify_sightings)."""
        cfg = self.config
        out = np.zeros(self.checked.shape, bool)
        sl = self.work_box()
        if not cfg.verify_sightings or sl is None or self.map_is_truth:
            return out
        m = self.mapper.global_map[self.goal_channel][sl] & ~self.ignored[sl] & ~self.checked[sl]
        if not m.any():  # the goal category not labelled yet: most steps
            return out
        v, band = self.votes[self.goal_channel - 2][sl][m], self.band_votes[sl][m]
        m[m] = (v >= 1) & (band <= v.astype(np.int32) + cfg.verify_max_misses) & ~self.trusted(v, band)
        out[sl] = big_pieces(m, cfg.min_target_cells)
        return out

    def goal_region(self, target: np.ndarray) -> np.ndarray:
        """`target` plus the low obstacle cells joined to it within support_reach_m (what
        the object stands on, navigator.agent.targets.support_region)."""
        reach = self.config.support_reach_m / self.config.planner.cell_size_m
        return support_region(target, self.mapper.global_map[OBSTACLE], self.mapper.tall, reach)

    def _decide(self, pose: Pose) -> int:
        g = self.mapper.global_map
        obstacle, explored = g[OBSTACLE], g[EXPLORED]
        rc, hd = self.mapper.agent_rc(pose), pose.heading_deg
        target = self._target = self.target_mask()  # the record's goal in "target" and "stop" mode
        if target.any():
            # exact: the object's approach on the fine field all the way (FMMPlanner.plan)
            res = self.planner.plan(obstacle, explored, self.goal_region(target), rc, hd, exact=True, explored_box=self.mapper.explored_box)
            # self.mode is still the last step's: a bump of the target approach's own step
            blocked = self._bumped and self.mode == "target" and self._blocked_near(target, rc)
            self.target_distance_m = res.distance_m
            if res.action == STOP or blocked:
                self.mode = "stop"
                return STOP
            if res.reachable and not res.failed:
                self.mode, self.goal_rc = "target", None
                return res.action
            self.ignored |= target  # seen but not reachable: keep exploring
            self.planner.reset_goal()
        if self.step < self.config.look_around_turns:
            self.mode = "look around"
            return TURN_LEFT
        sighting = self.sighting_mask()
        if sighting.any():
            res = self.planner.plan(obstacle, explored, self.goal_region(sighting), rc, hd, exact=True, explored_box=self.mapper.explored_box)
            if res.reachable and not res.failed and res.action != STOP:
                self.mode, self.goal_rc = "verify", None
                return res.action
            self.checked |= sighting  # reached without a second sighting, or unreachable
            self.planner.reset_goal()
        strategy = self.config.strategy
        xo = ExplorationObs(
            obstacle=obstacle, explored=explored, agent_rc=rc, heading_deg=hd, step=self.step,
            window_origin_rc=self.mapper.local_origin_rc, window_size_cells=(self.config.mapper.local_size_cells,) * 2,
            explored_box=self.mapper.explored_box,
        )
        if strategy == "frontier":
            self.mode = "frontier"
            return self.frontier.act(xo)
        if strategy == "semexp":
            return self._semexp_act(obstacle, explored, rc, hd)
        if strategy == "random":
            self.mode = "random"
            return self.random.act(xo)
        by_frontier = self.config.stall.fallback == "frontier"
        if self.config.stall.window_steps and by_frontier:
            self.frontier.visit(rc)  # the whole path counts as visited, not only fallback steps
        if self.stall.stalled(self.step, int(np.count_nonzero(explored))):
            if self.stall.trigger_steps[-1] == self.step:  # a new stall: drop our goal and the baseline's
                self.goal_rc = None
                self.planner.reset_goal()
                if by_frontier:
                    self.frontier.drop_goal()
                else:
                    self.random.switch_corner(self.step)
            self.mode = "stalled"
            return self.frontier.act(xo) if by_frontier else self.random.act(xo)
        if self.step < self.fallback_until_step:  # the fallback's hold (NavigatorConfig.fallback_hold_steps)
            self.mode = "random"
            return self.random.act(xo)
        # The network runs only where its output is used: a due prediction (see
        # _prediction_step) is made here, not on steps that drive to a mapped target or turn
        # in place; it stays due until a step gets here.
        fresh = self._prediction_due
        if fresh:
            with self._clock.timed("distance prediction"):
                self._predict()
        for _ in range(2):  # the chosen goal, then at most one re-choice in this step
            if self.goal_rc is None or fresh:
                self._choose(obstacle, explored, rc, hd)
            if self.goal_rc is None:
                self.mode = "random"
                self.fallback_until_step = self.step + 1 + self.config.fallback_hold_steps  # this step, then the hold
                return self.random.act(xo)
            goal = np.zeros_like(obstacle)
            goal[self.goal_rc] = True
            res = self.planner.plan(obstacle, explored, goal, rc, hd, explored_box=self.mapper.explored_box)
            if res.reachable and not res.failed and res.action != STOP:
                self.mode = "goal"
                return res.action
            self._done(self.goal_rc)  # reached (STOP) or failed: rule the spot out, choose again
        self.mode = "random"
        return TURN_LEFT

    def _blocked_near(self, target: np.ndarray, rc) -> bool:
        """After a blocked step of the target approach: whether it was taken within
        blocked_stop_radius_m of the goal, by the planner (the distance it was taken from,
        to the goal region) and in a straight line to the goal category's own cells (the
        region may hold a table beside a chair)."""
        r = self.config.blocked_stop_radius_m
        return r > 0 and self.target_distance_m <= r and nearest_cell_m(target, rc, self.config.planner.cell_size_m) <= r
