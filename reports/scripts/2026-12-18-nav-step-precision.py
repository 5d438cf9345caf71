"""Ours-CF's ms per step (navigator.eval.bench_nav.bench, one mp3d test house, 120 steps, 1 thread)
with the network in fp32 and in bf16 (reports/2026-12-18-cpu-precision.md section 1)."""

import json

import navigator.agent.distance as distance
import navigator.eval.runner as runner
from navigator.eval.bench_nav import bench

for native in (False, True):
    distance.cpu_bf16_is_native = lambda n=native: n  # the precision forced each way
    runner._model.cache_clear()
    ms = bench("data/exports/mp3d", 1, 1, 120, "mp3d")
    print("bf16" if native else "fp32", json.dumps({k: round(v, 1) for k, v in ms.items()}), flush=True)
