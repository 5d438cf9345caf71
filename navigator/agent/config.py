"""The Navigator's configuration: NavigatorConfig, frozen and validated on construction,
with the reason for each default beside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from datagen.explore.exploration import FrontierExpConfig, RandomExpConfig
from datagen.explore.mapper import MapperConfig
from datagen.explore.planner import PlannerConfig
from datagen.spec import SPEC
from navigator.agent.distance import BIN_VALUES, check_far_min_prob
from navigator.agent.observation import ObservationConfig
from navigator.agent.stall import StallConfig

NAV_STRATEGIES = ("pp", "cf", "def", "oracle", "random", "frontier", "semexp")
# the strategies that choose goals on a distance source (an export, the ground truth, a completion)
DISTANCE_STRATEGIES = ("pp", "cf", "def", "oracle")


@dataclass(frozen=True)
class NavigatorConfig:
    strategy: str = "cf"
    predict_every_steps: int = 1
    # strategy "semexp": SemExp's global policy sets a long-term goal this often (its
    # num_local_steps, 25), from the first step after the look-around (navigator/agent/semexp.py)
    semexp_every_steps: int = 25
    bin_value: str = "expected"  # "expected" or "midpoint" (see navigator/agent/distance.py)
    # A cell is "far" (the last, open bin: the strategies skip it, and all far sends the agent
    # to the random fallback) when that bin is the most likely one (None), or, when set,
    # when its probability is at least far_min_prob: a lower value trusts fewer "nearer"
    # readings (issue 20: on mp3d, far cells read nearer pulled Ours-CF off the fallback).
    far_min_prob: float | None = None
    # And, when set, a cell is far also when its value (the predicted distance in metres after
    # the smoothing; the Oracle's true one) is at least far_value_m: a "nearer" reading then
    # sets a mid-term goal only when it is near enough to be worth a detour (issue 20: on
    # long mp3d episodes the weak [4, 8) m readings made Ours-CF explore like FrontierExp).
    # Far cells are no candidates at all (select_goal), not even inside goal_tie_m of the best.
    # None: the bin rule alone.
    far_value_m: float | None = None
    # Once every candidate reads far (the random fallback), keep to the fallback for this
    # many more steps before a prediction may give a mid-term goal again: a single prediction's
    # "nearer" cell then does not break the random explorer's run to its corner (issue 20:
    # on long mp3d episodes Ours-CF switched between the two every few steps). A goal seen
    # meanwhile still ends it (the target comes first). 0: no hold (DESIGN.md read literally).
    fallback_hold_steps: int = 0
    # Keep each cell's latest prediction after the local window has moved off it, instead
    # of forgetting every cell outside the last prediction's window: a cell's distance to
    # the goal is the cell's, wherever the agent stands, so the frontier behind the agent
    # stays a candidate with the value it was last read at (issue 20: in an mp3d house of
    # 23 m the 12 m window holds only part of the frontier; on the small world, whose
    # houses it nearly covers, this was level, reports/2026-12-13-stall-fallback.md).
    # False: only the last window's cells have values (DESIGN.md read literally).
    keep_predictions: bool = False
    # The goal's predicted distance smoothed with a Gaussian of this sigma before the
    # argmin (navigator.agent.distance.smooth_value), so that a region of low values wins over
    # one cell's; 0: none (the strategies of DESIGN.md read literally). 0.5 m was chosen
    # on validation episodes before any test run (reports/2026-12-13-value-smoothing.md).
    # Not for the Oracle, whose distance is the ground truth.
    value_smoothing_m: float = 0.5
    frontier_radius_m: float = SPEC.map.frontier_radius_m  # B_exp
    # DEF's sector theta_d = 120 deg, read as the sector's full angle: cells within +-60 deg
    # of the heading (strategies.sector_mask; tests/test_navigator.py::test_sector_mask_geometry).
    # The paper says "a sector area in front of the agent with angle theta_d"; +-120 deg would
    # cover two thirds of the circle, most of it behind the 79 deg camera that saw the door.
    door_sector_deg: float = 120.0
    door_threshold: float = 0.5
    goal_keep_margin_m: float = 1.0  # hysteresis of the mid-term goal: each switch costs a new field and a turn
    # CF / DEF: predicted distances within this of the best are a tie, broken by planner
    # distance: with a flat prediction (a target far away) a hair's difference would send the
    # agent across the map and back. Chosen on validation episodes
    # (reports/2026-12-12-navigator-first-choices.md).
    goal_tie_m: float = 0.5
    goal_done_radius_m: float = 0.75  # a reached or failed mid-term goal rules out this disk
    # Goal cells are trusted when seen as the goal category in >= target_min_votes frames
    # and in >= target_min_vote_fraction of the frames whose band points fell on them (a
    # detector confuses a bed with a couch in a few frames, not in most), and when they
    # form a piece of >= min_target_cells cells.
    # Votes count a pixel's label only where its 3 x 3 neighbourhood has the same label: a
    # detector's mask bleeds over an object's silhouette onto the wall behind it, which
    # the depth puts up to a metre away (a couch "seen" on the wall behind it).
    target_min_votes: int = 2
    target_min_vote_fraction: float = 0.25
    # And, with target_plurality, only where no other category was labelled in more frames
    # (a bed that the detector called "couch" in 2 of 8 frames and "bed" in 6 is a bed):
    # unlike a higher share of all frames, misses do not count against a goal. Every method
    # alike; chosen on validation episodes (reports/2026-12-13-plurality.md). False: the
    # votes and the share alone.
    target_plurality: bool = True
    min_target_cells: int = 4
    # A sighting to verify: goal-category cells that one frame labelled (a piece of >=
    # min_target_cells) but that are not trusted yet. Every method alike drives towards it
    # until it is trusted (then it is the goal), reached, unreachable, or seen in more than
    # verify_max_misses frames without the label: a goal seen in a single frame while the
    # agent turned by would otherwise be left behind. Chosen on validation episodes
    # (reports/2026-12-13-verified-sightings.md). False: single sightings are ignored.
    verify_sightings: bool = True
    verify_max_misses: int = 2
    # The goal region adds to the goal cells the low (not tall, see datagen/explore/mapper.py)
    # obstacle cells joined to them within this reach: the stand under a tv, the table
    # under a plant, which the ground truth counts as the object (DESIGN.md section 3). A tv
    # stands up to 0.43 m behind its stand's front edge; without this its cells are cut off
    # from the floor and no method can stop at it.
    support_reach_m: float = 0.45
    # STOP also when a forward step towards the mapped goal was blocked (a collision)
    # within this distance of it, both by the planner (to the goal region) and in a
    # straight line (to the goal category's cells): the last stretch of the approach is
    # closed (a stand against a wall, a chair among others), and the goal is inside the 1 m
    # success distance with 0.2 m to spare for map error. 0: only at the stop radius.
    blocked_stop_radius_m: float = 0.8
    collision_min_move_m: float = 0.05
    # Turns in place (TURN_LEFT, 30 deg each) at the start of an episode before any
    # strategy acts, for every method alike: 11 turns show the whole circle around the start
    # (79 deg of view per frame), so the first mid-term goal is chosen on a map of all
    # directions rather than a 79 deg cone. A goal seen meanwhile ends the turning. 0: none.
    look_around_turns: int = 11
    seed: int = 0  # RandomExp's fallback draws its first corner from this
    mapper: MapperConfig = field(default_factory=MapperConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    random: RandomExpConfig = field(default_factory=RandomExpConfig)
    frontier: FrontierExpConfig = field(default_factory=FrontierExpConfig)
    stall: StallConfig = field(default_factory=StallConfig)  # a baseline when exploring stalls (navigator/agent/stall.py)
    # What act() accepts as a depth frame (navigator/agent/observation.py)
    observation: ObservationConfig = field(default_factory=ObservationConfig)

    def __post_init__(self) -> None:
        if self.strategy not in NAV_STRATEGIES:
            raise ValueError(f"unknown strategy {self.strategy!r}; expected one of {NAV_STRATEGIES}")
        check_far_min_prob(self.far_min_prob)
        if self.far_value_m is not None and not 0 < self.far_value_m < math.inf:
            raise ValueError(f"far_value_m must be > 0 and finite, or None, got {self.far_value_m}")
        if self.bin_value not in BIN_VALUES:
            raise ValueError(f"bin_value must be one of {BIN_VALUES}, got {self.bin_value!r}")
        if self.verify_max_misses < 0:
            raise ValueError(f"verify_max_misses must be >= 0, got {self.verify_max_misses}")
        if self.predict_every_steps < 1 or self.min_target_cells < 1 or self.target_min_votes < 1 or self.semexp_every_steps < 1:
            raise ValueError("predict_every_steps, semexp_every_steps, min_target_cells and target_min_votes must be >= 1")
        if not 0 <= self.value_smoothing_m < math.inf:
            raise ValueError(f"value_smoothing_m must be >= 0 and finite, got {self.value_smoothing_m}")
        if not isinstance(self.keep_predictions, bool):
            raise ValueError(f"keep_predictions must be True or False, got {self.keep_predictions!r}")
        if not isinstance(self.fallback_hold_steps, int) or self.fallback_hold_steps < 0:
            raise ValueError(f"fallback_hold_steps must be an integer >= 0, got {self.fallback_hold_steps!r}")
        if self.look_around_turns < 0:
            raise ValueError(f"look_around_turns must be >= 0, got {self.look_around_turns}")
        if not 0 <= self.target_min_vote_fraction <= 1:
            raise ValueError(f"target_min_vote_fraction must be in [0, 1], got {self.target_min_vote_fraction}")
        if not 0 < self.door_sector_deg <= 360 or not 0 <= self.door_threshold <= 1:
            raise ValueError("door_sector_deg must be in (0, 360] and door_threshold in [0, 1]")
        lengths = ("frontier_radius_m", "goal_keep_margin_m", "goal_done_radius_m", "collision_min_move_m", "support_reach_m",
                   "goal_tie_m", "blocked_stop_radius_m")
        negative = [f"{n} = {getattr(self, n)}" for n in lengths if not getattr(self, n) >= 0]
        if negative:
            raise ValueError(f"radii, margins and collision_min_move_m must be >= 0, got {', '.join(negative)}")
        if not isinstance(self.observation, ObservationConfig):
            raise ValueError(f"observation must be an ObservationConfig, got {type(self.observation).__name__}")
        if self.observation.median_limit_m <= self.mapper.camera.max_depth_m:
            # a frame of returns at the camera's range would be refused as millimetres
            raise ValueError(
                f"observation.median_limit_m {self.observation.median_limit_m} must exceed the camera's "
                f"max_depth_m {self.mapper.camera.max_depth_m}"
            )
