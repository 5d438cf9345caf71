"""The gymnasium environment of SemExp's global policy (issue 23): one environment step is
one long-term goal, i.e. up to `semexp_every_steps` (25) low-level steps of distnav's
simulator, mapper, planner and goal-found rule (the navigator's "semexp" strategy,
navigator/agent/semexp.py).

    env = SemExpEnv(SemExpEnvConfig(world="mp3d"))
    obs, info = env.reset(seed=0)        # the episode's look-around, up to the first query
    obs, reward, terminated, truncated, info = env.step(action)   # a pre-sigmoid (row, col) goal

Observation: {"map": (23, S, S) uint8 in {0, 1}, "orientation": 0..71, "goal": 0..5}
(navigator/agent/semexp.py `SemExpInput`). Action: two reals in [-bound, bound]
(stable-baselines3 clips its Gaussian sample to the box); the goal cell is
floor(sigmoid(a) x S) of the window the observation showed, SemExp's mapping.

Reward of a step, summed over its low-level steps (SemExp's code, reports/2026-12-17-semexp-reading.md
section 3): geodesic_reward_per_m (0.1) x the drop of the geodesic distance from the agent to
the goal's success region (every instance of the goal category, distance <= 1 m), plus
explored_reward_per_m2 (0.02) x the growth of the explored area in m^2, plus
`success_reward` at a successful STOP (0 by default: SemExp's code has none; issue 23 asks
for one to be considered, so it is a setting).

Episodes: a house of the configured world and split (training houses by default; a house
is kept for `episodes_per_house` episodes, since loading one costs about a second), a goal
category drawn uniformly among those with a findable, reachable instance, a start drawn
uniformly among the traversable cells at least success_distance_m + min_start_margin_m from
it (the evaluator's rule, navigator/eval/episodes.py), a uniform heading; the agent looks
around (11 turns in place) before the first query, as in the evaluator. An episode that
ends before its first query (a goal seen and reached during the look-around) leaves the
policy nothing to learn: the environment draws the next one. The episode ends at STOP
(terminated) or after max_steps low-level steps (truncated). At its end `info` holds
is_success, spl, steps, path_m, geodesic_m, house and goal; every step's `info["frames"]`
is the number of low-level steps it took.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from datagen.explore.mapper import EXPLORED
from datagen.spec import SPEC, STOP
from datagen.stage_cli import require
from datagen.world.camera import Pose
from datagen.world.categories import TARGET_CATEGORIES
from datagen.world.houses import SPLIT_SEEDS, house_seed
from datagen.world.scene import Scene
from datagen.world.simulator import SimConfig, Simulator
from datagen.world.topdown import TopDownMaps
from datagen.world.worlds import DEFAULT_WORLD, WORLDS, unknown_world
from navigator.agent.config import NavigatorConfig
from navigator.agent.navigator import Navigator
from navigator.agent.semexp import NUM_INPUT_CHANNELS, NUM_ORIENTATIONS, SemExpInput, semexp_input
from navigator.eval.episodes import EpisodeSpec, SuiteConfig, findable_distance_maps, load_house, start_mask
from navigator.eval.oracles import OracleSemanticMap
from navigator.eval.runner import SENSOR, world_navigator


@dataclass(frozen=True)
class House:
    """A house the environment runs episodes in: its scene, top-down maps, the (6, H, W)
    geodesic distance to every instance (`gt`: success and reward) and to the findable ones
    (`near`: where episodes may start, l of SPL)."""

    key: int
    scene: Scene
    topdown: TopDownMaps
    gt: np.ndarray
    near: np.ndarray


def make_house(key: int, scene: Scene, td: TopDownMaps, gt: np.ndarray) -> House:
    return House(key, scene, td, gt, findable_distance_maps(SuiteConfig(), scene, td, gt))


class ProceduralHouses:
    """Houses 0..num_houses-1 of a world's split, drawn uniformly."""

    def __init__(self, world: str, split: str, num_houses: int | None = None):
        lo, hi = SPLIT_SEEDS[split]
        self.world, self.split, self.num_houses = world, split, num_houses or hi - lo

    def __call__(self, rng: np.random.Generator) -> House:
        seed = house_seed(self.split, int(rng.integers(self.num_houses)))
        return make_house(seed, *load_house(seed, self.world))


@dataclass(frozen=True)
class SemExpEnvConfig:
    world: str = DEFAULT_WORLD
    split: str = "train"  # the houses of training; validation is the evaluator's (navigator/rl/train.py)
    num_houses: int | None = None  # houses 0..n-1 of the split; None: all of them
    episodes_per_house: int = 10
    semantics: str = "detector"  # "detector" frames, or "gt_map" (the paper's -GT: the true map in the explored area)
    max_steps: int = SPEC.agent.max_steps
    success_distance_m: float = SPEC.agent.success_distance_m
    min_start_margin_m: float = 1.0
    geodesic_reward_per_m: float = 0.1
    explored_reward_per_m2: float = 0.02
    success_reward: float = 0.0
    action_bound: float = 5.0  # sigmoid(5) = 0.993: the box reaches all but the outer cell of the window
    navigator: NavigatorConfig = field(default_factory=lambda: NavigatorConfig(strategy="semexp"))

    def __post_init__(self) -> None:
        require(self.world in WORLDS, "world", self.world, unknown_world(self.world, "world"))
        require(self.split in SPLIT_SEEDS, "split", self.split, f"unknown split {self.split!r}; expected one of {list(SPLIT_SEEDS)}")
        require(self.semantics in ("detector", "gt_map"), "semantics", self.semantics,
                f"semantics must be 'detector' or 'gt_map', got {self.semantics!r}")
        require(self.navigator.strategy == "semexp", "navigator.strategy", self.navigator.strategy,
                f"the environment drives the 'semexp' strategy, got {self.navigator.strategy!r}")
        for name in ("episodes_per_house", "max_steps"):
            require(getattr(self, name) >= 1, name, getattr(self, name), f"{name} must be >= 1, got {getattr(self, name)}")
        require(self.num_houses is None or self.num_houses >= 1, "num_houses", self.num_houses,
                f"num_houses must be >= 1 or None, got {self.num_houses}")
        for name in ("success_distance_m", "action_bound"):
            require(getattr(self, name) > 0, name, getattr(self, name), f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("min_start_margin_m", "geodesic_reward_per_m", "explored_reward_per_m2", "success_reward"):
            v = getattr(self, name)
            require(math.isfinite(v) and v >= 0, name, v, f"{name} must be finite and >= 0, got {v}")


class SemExpEnv(gym.Env):
    """See the module docstring. `houses`: where episodes happen (default: the configured
    world's split, ProceduralHouses); any callable rng -> House will do."""

    metadata = {"render_modes": []}

    def __init__(self, config: SemExpEnvConfig | None = None, houses: Callable[[np.random.Generator], House] | None = None):
        super().__init__()
        self.config = cfg = config or SemExpEnvConfig()
        self.houses = houses or ProceduralHouses(cfg.world, cfg.split, cfg.num_houses)
        n = cfg.navigator.mapper.local_size_cells
        self.observation_space = spaces.Dict({
            "map": spaces.Box(0, 1, (NUM_INPUT_CHANNELS, n, n), np.uint8),
            "orientation": spaces.Discrete(NUM_ORIENTATIONS),
            "goal": spaces.Discrete(len(TARGET_CATEGORIES)),
        })
        b = cfg.action_bound
        self.action_space = spaces.Box(-b, b, (2,), np.float32)
        self.house: House | None = None
        self._house_episodes = 0
        self.episode: EpisodeSpec | None = None
        self.nav: Navigator | None = None
        self.sim: Simulator | None = None
        self._query: SemExpInput | None = None

    # -- episodes -----------------------------------------------------------------------
    def _draw_episode(self) -> EpisodeSpec | None:
        """A goal and start in the current house by the evaluator's rule; None if none."""
        cfg, h, rng = self.config, self.house, self.np_random
        td = h.topdown
        min_d = cfg.success_distance_m + cfg.min_start_margin_m
        ok = start_mask(h.near, h.gt, td.traversable, min_d)
        usable = [t for t in range(len(TARGET_CATEGORIES)) if ok[t].any()]
        if not usable:
            return None
        t = usable[int(rng.integers(len(usable)))]
        cells = np.argwhere(ok[t])
        r, c = cells[int(rng.integers(len(cells)))]
        x, y = td.grid.cell_center_m(r, c)
        return EpisodeSpec(self._house_episodes, h.key, TARGET_CATEGORIES[t], (float(x), float(y), float(rng.uniform(0, 360))),
                           float(h.near[t, r, c]) - cfg.success_distance_m)

    def _next_house(self) -> None:
        if self.house is None or self._house_episodes >= self.config.episodes_per_house:
            self.house, self._house_episodes = self.houses(self.np_random), 0

    def _distance_m(self, pose: Pose) -> float:
        """Geodesic distance from the pose to the goal's success region (every instance)."""
        h, t = self.house, TARGET_CATEGORIES.index(self.episode.goal)
        r, c = h.topdown.grid.cell_index(np.array([pose.x_m, pose.y_m]))
        d = float(h.gt[t, r, c]) if 0 <= r < h.gt.shape[1] and 0 <= c < h.gt.shape[2] else math.inf
        return max(d - self.config.success_distance_m, 0.0)

    def _explored_m2(self) -> float:
        cell = self.nav.mapper.config.cell_size_m
        return float(np.count_nonzero(self.nav.mapper.global_map[EXPLORED])) * cell * cell

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """A new episode, run up to the policy's first query. options={"episode": spec,
        "house": House}: that episode (and house) instead of a drawn one."""
        super().reset(seed=seed)
        options = options or {}
        for _ in range(100):
            if "house" in options:
                self.house, self._house_episodes = options["house"], 0
            else:
                self._next_house()
            spec = options.get("episode") or self._draw_episode()
            self._house_episodes += 1
            if spec is None:  # a house with no usable goal: the next one
                self.house = None
                continue
            if self._start(spec):
                return self._query.to_obs(), {"house": self.house.key, "goal": spec.goal}
            if "episode" in options:
                raise ValueError(f"episode {spec} ends in its look-around, before the policy's first query")
        raise RuntimeError("100 episodes in a row ended before the policy's first query (or had no usable goal)")

    def _start(self, spec: EpisodeSpec) -> bool:
        """Start `spec`; run until the first query. False if it ends before one."""
        cfg, h = self.config, self.house
        self.episode = spec
        ncfg = world_navigator(cfg.navigator, cfg.world)
        override = OracleSemanticMap(h.topdown) if cfg.semantics == "gt_map" else None
        self.nav = Navigator(ncfg, map_override=override)
        rng = np.random.default_rng(self.np_random.integers(2**63))
        self.sim = Simulator(h.scene, h.topdown, SimConfig(semantic_mode=SENSOR[cfg.semantics]), rng=rng)
        self.nav.reset(spec.goal)
        obs = self.sim.reset(Pose(*spec.start))
        self.steps, self.path_m, self.done = 0, 0.0, False
        self.nav.observe(obs)
        while not self.nav.long_term_goal_due:
            if self._low_level_step():
                return False
        self._query = self.nav.semexp_query()
        self._distance_now = self._distance_m(self.sim.pose)
        self._explored_now = self._explored_m2()
        return True

    # -- one low-level step -------------------------------------------------------------
    def _low_level_step(self) -> str | None:
        """decide(), the simulator's step and the next observe(); how the episode ended:
        None (it goes on), "stop" or "steps" (max_steps taken)."""
        action = self.nav.decide()
        self.steps += 1
        if action == STOP:
            return "stop"
        before = self.sim.pose
        obs = self.sim.step(action)
        self.path_m += math.hypot(obs.pose.x_m - before.x_m, obs.pose.y_m - before.y_m)
        if self.steps >= self.config.max_steps:
            return "steps"
        self.nav.observe(obs)
        return None

    def step(self, action):
        if self.done or self._query is None:
            raise RuntimeError("step() after the episode's end: call reset()")
        cfg = self.config
        self.nav.set_long_term_goal(np.asarray(action, np.float64), self._query)
        steps0 = self.steps
        while not (ended := self._low_level_step()) and not self.nav.long_term_goal_due:
            pass
        # the rewards of the low-level steps, summed: the drop over the whole step
        d = self._distance_m(self.sim.pose)
        reward = cfg.geodesic_reward_per_m * (self._distance_now - d) if math.isfinite(d) and math.isfinite(self._distance_now) else 0.0
        explored = self._explored_m2()
        reward += cfg.explored_reward_per_m2 * (explored - self._explored_now)
        self._distance_now, self._explored_now = d, explored
        info: dict = {"frames": self.steps - steps0}  # the low-level steps of this step
        if ended:
            self.done = True
            success = ended == "stop" and d <= 0.0
            reward += cfg.success_reward * success
            l_m = self.episode.geodesic_m
            info |= {"is_success": bool(success), "spl": float(success) * l_m / max(l_m, self.path_m) if l_m > 0 else float(success),
                    "steps": self.steps, "path_m": self.path_m, "geodesic_m": l_m, "house": self.house.key, "goal": self.episode.goal}
            pose = self.sim.pose
            self._query = semexp_input(self.nav.mapper, self.nav.visited, pose, TARGET_CATEGORIES.index(self.episode.goal))
        else:
            self._query = self.nav.semexp_query()
        return self._query.to_obs(), float(reward), ended == "stop", ended == "steps", info
