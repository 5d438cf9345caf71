"""Issue 20, session 22: rows of several evaluation runs on the same episodes, by start
distance l, and each row paired with a reference row (95 % percentile bootstrap of the mean
difference, 5,000 resamples, seed 0).

    python reports/scripts/2026-12-18-far-value.py REF_RUN:METHOD RUN:METHOD [RUN:METHOD ...]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

BUCKETS_M = ((0.0, 10.0), (10.0, 15.0), (15.0, float("inf")))


def records(spec: str) -> tuple[str, dict[int, dict]]:
    run, method = spec.rsplit(":", 1)
    out = {}
    for line in (Path(run) / "records.jsonl").read_text().splitlines():
        j = json.loads(line) if line.strip() else {}
        if j.get("kind") == "episode" and j["record"]["method"] == method:
            out[j["record"]["episode_id"]] = j["record"]
    if not out:
        raise SystemExit(f"{run}/records.jsonl: no episode of method {method!r}")
    return f"{Path(run).name}:{method}", out


def interval(d: np.ndarray, rng: np.random.Generator) -> str:
    idx = rng.integers(0, len(d), size=(5000, len(d)))
    lo, hi = np.percentile(d[idx].mean(axis=1), [2.5, 97.5])
    return f"{d.mean():+.3f} [{lo:+.3f}, {hi:+.3f}]"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("ref")
    ap.add_argument("rows", nargs="+")
    a = ap.parse_args()
    ref_name, ref = records(a.ref)
    rows = [records(s) for s in a.rows]
    ids = sorted(set(ref).intersection(*(r for _, r in rows)))
    print(f"{len(ids)} common episodes; reference {ref_name}\n")
    head = "| row | episodes | success | SPL | " + " | ".join(f"l {lo:g}-{hi:g} m (n, success)" for lo, hi in BUCKETS_M) + " |"
    print(head)
    print("|" + "---|" * (4 + len(BUCKETS_M)))
    for name, r in [(ref_name, ref), *rows]:
        cells = []
        for lo, hi in BUCKETS_M:
            b = [r[i] for i in ids if lo <= ref[i]["geodesic_m"] < hi]
            cells.append(f"{len(b)}, {np.mean([x['success'] for x in b]):.2f}" if b else "0, -")
        print(f"| {name} | {len(ids)} | {np.mean([r[i]['success'] for i in ids]):.3f} | {np.mean([r[i]['spl'] for i in ids]):.3f} | "
              + " | ".join(cells) + " |")
    print()
    for name, r in rows:
        rng = np.random.default_rng(0)
        ds = np.array([float(r[i]["success"]) - float(ref[i]["success"]) for i in ids])
        dp = np.array([r[i]["spl"] - ref[i]["spl"] for i in ids])
        long_ = [i for i in ids if ref[i]["geodesic_m"] >= BUCKETS_M[-1][0]]
        dl = np.array([float(r[i]["success"]) - float(ref[i]["success"]) for i in long_])
        print(f"{name} - {ref_name}: success {interval(ds, rng)}, SPL {interval(dp, rng)}; "
              f"success at l >= {BUCKETS_M[-1][0]:g} m ({len(long_)}) {interval(dl, rng) if len(dl) else '-'}")


if __name__ == "__main__":
    main()
