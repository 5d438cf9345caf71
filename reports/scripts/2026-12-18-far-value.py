"""Issue 20, session 22: rows of several evaluation runs on the same episodes, by start
distance l, and each row paired with a reference row (95 % percentile bootstrap of the mean
difference, 5,000 resamples, seed 0).

    python reports/scripts/2026-12-18-far-value.py REF_RUN:METHOD RUN:METHOD [RUN:METHOD ...]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from navigator.eval.records import read_records
from navigator.eval.report import paired_bootstrap_diff

BUCKETS_M = ((0.0, 10.0), (10.0, 15.0), (15.0, float("inf")))


def records(spec: str) -> tuple[str, dict[int, dict]]:
    run, method = spec.rsplit(":", 1)
    out = {r.record["episode_id"]: r.record for r in read_records(Path(run) / "records.jsonl").results if r.record["method"] == method}
    if not out:
        raise SystemExit(f"{run}/records.jsonl: no episode of method {method!r}")
    return f"{Path(run).name}:{method}", out


def interval(a: list[float], b: list[float], rng: np.random.Generator) -> str:
    mean, lo, hi = paired_bootstrap_diff(a, b, rng, n_boot=5000)
    return f"{mean:+.3f} [{lo:+.3f}, {hi:+.3f}]"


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
        long_ = [i for i in ids if ref[i]["geodesic_m"] >= BUCKETS_M[-1][0]]
        success = interval([float(r[i]["success"]) for i in ids], [float(ref[i]["success"]) for i in ids], rng)
        spl = interval([r[i]["spl"] for i in ids], [ref[i]["spl"] for i in ids], rng)
        far = interval([float(r[i]["success"]) for i in long_], [float(ref[i]["success"]) for i in long_], rng) if long_ else "-"
        print(f"{name} - {ref_name}: success {success}, SPL {spl}; success at l >= {BUCKETS_M[-1][0]:g} m ({len(long_)}) {far}")


if __name__ == "__main__":
    main()
