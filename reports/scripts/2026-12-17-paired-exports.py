"""Ours-CF of two runs on the same episodes, paired: success and SPL of each, the
difference a - b with a 95 % percentile bootstrap interval (2,000 resamples, seed 0).

    python reports/scripts/2026-12-17-paired-exports.py RUN_A RUN_B [--method Ours-CF]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def records(run: str, method: str) -> dict[int, dict]:
    out = {}
    for line in (Path(run) / "records.jsonl").read_text().splitlines():
        j = json.loads(line) if line.strip() else {}
        if j.get("kind") == "episode" and j["record"]["method"] == method:
            out[j["record"]["episode_id"]] = j["record"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--method", default="Ours-CF")
    ap.add_argument("--method-b", default=None, help="the method of run b (default: --method)")
    args = ap.parse_args()
    a, b = records(args.a, args.method), records(args.b, args.method_b or args.method)
    ids = sorted(set(a) & set(b))
    if not ids:
        raise SystemExit(f"no episode of {args.method} in both {args.a} and {args.b}")
    rng = np.random.default_rng(0)
    print(f"{len(ids)} episodes in both")
    for k in ("success", "spl"):
        d = np.array([float(a[i][k]) - float(b[i][k]) for i in ids])
        boot = [d[rng.integers(len(d), size=len(d))].mean() for _ in range(2000)]
        lo, hi = np.percentile(boot, [2.5, 97.5])
        print(f"{k}: a {np.mean([a[i][k] for i in ids]):.3f}, b {np.mean([b[i][k] for i in ids]):.3f}, "
              f"a - b {d.mean():+.3f} [{lo:+.3f}, {hi:+.3f}]")


if __name__ == "__main__":
    main()
