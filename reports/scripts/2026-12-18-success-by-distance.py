"""Issue 20, session 23: success by start distance l for rows of evaluation runs on the same
episodes, as one PNG (bars with 95 % percentile bootstrap intervals, 2,000 resamples, seed 0).

    python reports/scripts/2026-12-18-success-by-distance.py OUT.png RUN:METHOD[=LABEL] [RUN:METHOD[=LABEL] ...]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from navigator.eval.records import read_records  # noqa: E402
from navigator.eval.report import bootstrap_ci  # noqa: E402

BUCKETS_M = ((0.0, 10.0), (10.0, 15.0), (15.0, float("inf")))


def row(spec: str) -> tuple[str, dict[int, dict]]:
    spec, _, label = spec.partition("=")
    run, method = spec.rsplit(":", 1)
    recs = {r.record["episode_id"]: r.record for r in read_records(Path(run) / "records.jsonl").results if r.record["method"] == method}
    if not recs:
        raise SystemExit(f"{run}/records.jsonl: no episode of method {method!r}")
    return label or f"{Path(run).name}:{method}", recs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("rows", nargs="+")
    a = ap.parse_args()
    rows = [row(s) for s in a.rows]
    common = sorted(set.intersection(*(set(r) for _, r in rows)))
    ref = rows[0][1]
    labels = [f"l < {BUCKETS_M[0][1]:.0f} m", *(f"{lo:.0f}-{hi:.0f} m" for lo, hi in BUCKETS_M[1:-1]), f"l >= {BUCKETS_M[-1][0]:.0f} m"]
    fig, ax = plt.subplots(figsize=(10, 4), dpi=120)
    width = 0.8 / len(rows)
    for i, (name, recs) in enumerate(rows):
        rng = np.random.default_rng(0)
        means, errs, counts = [], [[], []], []
        for lo, hi in BUCKETS_M:
            ids = [k for k in common if lo <= ref[k]["geodesic_m"] < hi]
            m, low, high = bootstrap_ci([float(recs[k]["success"]) for k in ids], rng)
            means.append(m)
            errs[0].append(m - low)
            errs[1].append(high - m)
            counts.append(len(ids))
        ax.bar(np.arange(len(BUCKETS_M)) + (i - (len(rows) - 1) / 2) * width, means, width, yerr=errs, capsize=3, label=name)
    ax.set_xticks(np.arange(len(BUCKETS_M)), [f"{t}\n({n} episodes)" for t, n in zip(labels, counts)])
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1.05)
    ax.set_title(f"Success by start distance ({len(common)} episodes, 95 % bootstrap intervals)")
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.tight_layout()
    fig.savefig(a.out)
    print(f"{a.out}: {len(rows)} rows, {len(common)} episodes")


if __name__ == "__main__":
    main()
