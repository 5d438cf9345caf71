"""Issue 20, session 24: two rows pooled over several evaluation runs of disjoint episodes
(e.g. two draws of test houses), paired episode by episode (95 % percentile bootstrap of
the mean difference A - B, 5,000 resamples, seed 0).

    python reports/scripts/2026-12-18-pooled-draws.py RUN:METHOD[,RUN:METHOD...] RUN:METHOD[,RUN:METHOD...]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from navigator.eval.records import read_records
from navigator.eval.report import paired_bootstrap_diff


def pooled(specs: str) -> dict[int, dict]:
    out: dict[int, dict] = {}
    for spec in specs.split(","):
        run, method = spec.rsplit(":", 1)
        got = {r.record["episode_id"]: r.record for r in read_records(Path(run) / "records.jsonl").results if r.record["method"] == method}
        if not got:
            raise SystemExit(f"{run}/records.jsonl: no episode of method {method!r}")
        if got.keys() & out.keys():
            raise SystemExit(f"{run}: episodes already pooled from another run (the runs must be disjoint)")
        out.update(got)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("a")
    ap.add_argument("b")
    args = ap.parse_args()
    a, b = pooled(args.a), pooled(args.b)
    if a.keys() != b.keys():
        raise SystemExit(f"the two rows hold different episodes ({len(a)} and {len(b)})")
    ids = sorted(a)
    print(f"{len(ids)} episodes")
    for field in ("success", "spl"):
        x = [float(a[i][field]) for i in ids]
        y = [float(b[i][field]) for i in ids]
        mean, lo, hi = paired_bootstrap_diff(x, y, np.random.default_rng(0), n_boot=5000)
        print(f"{field}: A {np.mean(x):.3f}, B {np.mean(y):.3f}, A - B {mean:+.3f} [{lo:+.3f}, {hi:+.3f}]")


if __name__ == "__main__":
    main()
