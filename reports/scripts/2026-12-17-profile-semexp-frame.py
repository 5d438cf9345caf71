"""Issue 23: where a SemExp training frame goes. One SemExpEnv on mp3d train houses 0-19,
random long-term goals, 1,500 frames under cProfile (reports/2026-12-17-semexp-baseline.md).

    python reports/scripts/2026-12-17-profile-semexp-frame.py
"""

from __future__ import annotations

import cProfile
import pstats
import time

import cv2
import numpy as np
import torch

from navigator.rl.env import SemExpEnv, SemExpEnvConfig


def main(frames_wanted: int = 1500) -> None:
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    env = SemExpEnv(SemExpEnvConfig(world="mp3d", num_houses=20))
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    frames, prof, t0 = 0, cProfile.Profile(), time.perf_counter()
    prof.enable()
    while frames < frames_wanted:
        _, _, term, trunc, info = env.step(rng.uniform(-5, 5, 2).astype(np.float32))
        frames += info.get("frames", 0)
        if term or trunc:
            env.reset()
    prof.disable()
    print(f"{frames} frames in {time.perf_counter() - t0:.1f} s")
    pstats.Stats(prof).sort_stats("tottime").print_stats(25)


if __name__ == "__main__":
    main()
