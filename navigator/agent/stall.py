"""Stall detection: the navigator's way out of a goal choice that has stopped exploring.

A distance model that is unsure of a goal puts about the same value on many B_exp cells,
and the argmin then swings between far-apart cells as the map and the local window move
(the window re-centres every 25 steps and with it the prediction): the agent walks back
and forth over rooms it has already seen and the explored area stops growing. DESIGN.md's
strategies fall back to random exploration only when every candidate is in the last bin;
this monitor adds the second trigger that such an agent needs: when the explored area has
grown by less than `min_gain_m2` over the last `window_steps` steps of strategy driving,
the navigator explores with a baseline for `fallback_steps` steps, then goes back to its
strategy and watches a fresh window. The baseline (`fallback`) is FrontierExp, the
nearest frontier cell away from the agent's whole path so far (its own region of
spurious frontier is what stalled the strategy), or RandomExp from its next corner.

    monitor = StallMonitor(StallConfig(window_steps=50), cell_size_m=0.05)
    monitor.reset()
    if monitor.stalled(step, explored_cells): ...   # once per strategy step
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

STALL_FALLBACKS = ("frontier", "random")


@dataclass(frozen=True)
class StallConfig:
    # 50 steps, 1 m^2, 50 steps of FrontierExp: chosen on validation episodes
    # (reports/2026-12-13-stall-fallback.md);
    # 0: no stall detection (DESIGN.md's strategies read literally)
    window_steps: int = 50
    min_gain_m2: float = 1.0
    fallback_steps: int = 50
    fallback: str = "frontier"  # "frontier" (FrontierExp) or "random" (RandomExp)

    def __post_init__(self) -> None:
        if self.fallback not in STALL_FALLBACKS:
            raise ValueError(f"fallback must be one of {STALL_FALLBACKS}, got {self.fallback!r}")
        if self.window_steps < 0:
            raise ValueError(f"window_steps must be >= 0 (0: off), got {self.window_steps}")
        if self.min_gain_m2 < 0:
            raise ValueError(f"min_gain_m2 must be >= 0, got {self.min_gain_m2}")
        if self.fallback_steps < 1:
            raise ValueError(f"fallback_steps must be >= 1, got {self.fallback_steps}")


class StallMonitor:
    def __init__(self, config: StallConfig, cell_size_m: float):
        if cell_size_m <= 0:
            raise ValueError(f"cell_size_m must be > 0, got {cell_size_m}")
        self.config = config
        self.min_gain_cells = config.min_gain_m2 / cell_size_m**2
        self.reset()

    def reset(self) -> None:
        self._counts: deque[int] = deque(maxlen=self.config.window_steps + 1)
        self.fallback_until = -1  # the first step after the current fallback
        self.trigger_steps: list[int] = []  # steps at which a fallback began (for logs)

    def stalled(self, step: int, explored_cells: int) -> bool:
        """Whether step `step` (of an episode, increasing) is a fallback step: one of the
        `fallback_steps` after a stall, or the step at which the explored area, then
        `explored_cells`, is seen to have grown less than min_gain_m2 over window_steps."""
        cfg = self.config
        if cfg.window_steps == 0:
            return False
        if step < self.fallback_until:
            return True
        self._counts.append(int(explored_cells))
        if len(self._counts) <= cfg.window_steps or self._counts[-1] - self._counts[0] >= self.min_gain_cells:
            return False
        self.fallback_until = step + cfg.fallback_steps
        self.trigger_steps.append(step)
        self._counts.clear()  # after the fallback, a full new window before the next one
        return True
