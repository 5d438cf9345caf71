"""Statistics and report tables of the ObjectNav evaluation (success rate, SPL, table I-IV).

The evaluator produces one record per (method, episode)::

    {"method": "Ours-PP", "episode_id": 7, "goal": "chair", "house_seed": 1100003,
     "success": True, "spl": 0.61, "steps": 143, "path_m": 21.0, "geodesic_m": 12.8,
     "seconds": 9.4}

and calls, in order::

    summary = summarize(records)                         # per method x goal, with 95% CIs
    diffs = paired_differences(records, "Ours-PP", ["RandomExp", "FrontierExp"])
    write_report(out_dir, records, summary, diffs,
                 extra_sections={"Table I": table_i_markdown(confusion, (1, 2, 4, 8, inf)),
                                 "Timing": timing_markdown({"semantic mapping": 12.0})})

Intervals are percentile bootstraps over episodes (success and SPL of one cell use the same
resampled episodes; a paired difference resamples the shared episodes jointly). Every
bootstrap draws from its own Generator, seeded from (seed, method name, category), so a
cell's interval does not depend on which other methods are summarised, and the same seed
gives the same numbers. Undefined values (no episodes, a bin never predicted) are nan in
the numbers, "—" in the tables and null in results.json.
"""

from __future__ import annotations

import itertools
import json
import math
import zlib
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from datagen.world.bins import validate_partition
from datagen.world.categories import TARGET_CATEGORIES
from navigator.agent.record import TIMING_STAGES

AVERAGE = "average"
CATEGORIES: tuple[str, ...] = (*TARGET_CATEGORIES, AVERAGE)
# The paper's table IV (ms per step; distance prediction measured on a GTX 1060).
PAPER_TIMING_MS: dict[str, float] = {
    "semantic mapping": 31.9, "distance prediction": 2.7, "goal selection": 54.6, "total": 89.2,
}
TIMING_MODULES: tuple[str, ...] = TIMING_STAGES  # the navigator's stages (StepRecord.timing_ms)
DASH = "—"
_MAX_DRAWS_PER_CHUNK = 4_000_000  # bounds the resample index matrix (n_boot x n) in memory


# ----------------------------------------------------------------------------- statistics

def _as_values(values: Iterable[float] | np.ndarray, name: str = "values") -> np.ndarray:
    arr = np.asarray(list(values) if not isinstance(values, np.ndarray) else values, dtype=np.float64).ravel()
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {int(np.sum(~np.isfinite(arr)))} non-finite of {arr.size}")
    return arr


def _check_boot(n_boot: int, level: float) -> None:
    if int(n_boot) < 1:
        raise ValueError(f"n_boot must be >= 1, got {n_boot}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level}")


def _bootstrap(arr: np.ndarray, rng: np.random.Generator, n_boot: int, level: float) -> tuple[float, float, float]:
    n = arr.size
    if n == 0:
        return (math.nan, math.nan, math.nan)
    means = np.empty(n_boot, dtype=np.float64)
    rows = max(1, _MAX_DRAWS_PER_CHUNK // n)
    for start in range(0, n_boot, rows):  # chunks of a vectorised resample, only for memory
        stop = min(n_boot, start + rows)
        idx = rng.integers(0, n, size=(stop - start, n))
        means[start:stop] = arr[idx].mean(axis=1)
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(means, [alpha, 1.0 - alpha])
    return (float(arr.mean()), float(lo), float(hi))


def bootstrap_ci(values: Iterable[float] | np.ndarray, rng: np.random.Generator, n_boot: int = 2000,
                 level: float = 0.95) -> tuple[float, float, float]:
    """Mean of `values` and its percentile-bootstrap interval: (mean, lo, hi); nan's if empty."""
    _check_boot(n_boot, level)
    return _bootstrap(_as_values(values), rng, int(n_boot), level)


def paired_bootstrap_diff(a: Iterable[float] | np.ndarray, b: Iterable[float] | np.ndarray,
                          rng: np.random.Generator, n_boot: int = 2000,
                          level: float = 0.95) -> tuple[float, float, float]:
    """Mean of a - b over paired episodes and its bootstrap interval (pairs resampled jointly)."""
    _check_boot(n_boot, level)
    xa, xb = _as_values(a, "a"), _as_values(b, "b")
    if xa.size != xb.size:
        raise ValueError(f"paired samples differ in length: len(a)={xa.size}, len(b)={xb.size}")
    return _bootstrap(xa - xb, rng, int(n_boot), level)


def _cell_rng(seed: int, *keys: str) -> np.random.Generator:
    """A Generator seeded from the run seed and stable hashes of the cell's names."""
    return np.random.default_rng([int(seed), *(zlib.crc32(k.encode("utf-8")) for k in keys)])


def _check_record(r: Mapping[str, Any]) -> None:
    for key in ("method", "episode_id", "goal", "success", "spl", "steps"):
        if key not in r:
            raise ValueError(f"record lacks key {key!r}: {dict(r)}")
    if r["goal"] not in TARGET_CATEGORIES:
        raise ValueError(f"record goal {r['goal']!r} is not one of {TARGET_CATEGORIES}")
    spl = float(r["spl"])
    if not 0.0 <= spl <= 1.0:  # also rejects nan
        raise ValueError(f"record spl must lie in [0, 1], got {r['spl']} ({r['method']}, episode {r['episode_id']})")
    if not bool(r["success"]) and spl > 0.0:
        raise ValueError(f"record has spl {spl} > 0 without success ({r['method']}, episode {r['episode_id']})")


def _methods_in_order(records: Sequence[Mapping[str, Any]]) -> list[str]:
    return list(dict.fromkeys(str(r["method"]) for r in records))


def summarize(records: Sequence[Mapping[str, Any]], methods: list[str] | None = None, seed: int = 0,
              n_boot: int = 2000, level: float = 0.95) -> dict:
    """Success and SPL per method and goal category (plus "average" over all its episodes).

    Returns {"seed", "n_boot", "level", "categories", "methods": [names],
    "cells": {method: {category: {"n", "success", "success_lo", "success_hi", "spl",
    "spl_lo", "spl_hi", "steps"}}}}; a method in `methods` without records gets n = 0 and nan.
    """
    _check_boot(n_boot, level)
    for r in records:
        _check_record(r)
    names = _methods_in_order(records) if methods is None else list(methods)
    cells: dict[str, dict[str, dict[str, float | int]]] = {}
    for m in names:
        mine = [r for r in records if r["method"] == m]
        cells[m] = {}
        for cat in CATEGORIES:
            sel = mine if cat == AVERAGE else [r for r in mine if r["goal"] == cat]
            succ = np.array([float(bool(r["success"])) for r in sel])
            spl = np.array([float(r["spl"]) for r in sel])
            # The same seed for both metrics: both intervals resample the same episodes.
            s = _bootstrap(succ, _cell_rng(seed, m, cat), n_boot, level)
            p = _bootstrap(spl, _cell_rng(seed, m, cat), n_boot, level)
            steps = float(np.mean([float(r["steps"]) for r in sel])) if sel else math.nan
            cells[m][cat] = {"n": len(sel), "success": s[0], "success_lo": s[1], "success_hi": s[2],
                             "spl": p[0], "spl_lo": p[1], "spl_hi": p[2], "steps": steps}
    return {"seed": int(seed), "n_boot": int(n_boot), "level": float(level), "categories": list(CATEGORIES),
            "methods": names, "cells": cells}


def _by_episode(records: Sequence[Mapping[str, Any]], method: str) -> dict[int, Mapping[str, Any]]:
    out: dict[int, Mapping[str, Any]] = {}
    for r in records:
        if r["method"] == method:
            eid = int(r["episode_id"])
            if eid in out:
                raise ValueError(f"method {method!r} has episode_id {eid} twice")
            out[eid] = r
    if not out:
        raise ValueError(f"method {method!r} has no records")
    return out


def paired_differences(records: Sequence[Mapping[str, Any]], ours: str, against: list[str], seed: int = 0,
                       n_boot: int = 2000, level: float = 0.95) -> list[dict]:
    """Ours minus each baseline in success and SPL over the episodes both ran (by episode_id).

    One dict per baseline: "ours", "against", "n" (shared episodes), "success_diff",
    "success_lo", "success_hi", "success_significant", and the same for "spl_*";
    significant means the interval excludes 0.
    """
    _check_boot(n_boot, level)
    for r in records:
        _check_record(r)
    mine = _by_episode(records, ours)
    out = []
    for base in against:
        theirs = _by_episode(records, base)
        shared = sorted(set(mine) & set(theirs))
        row: dict[str, Any] = {"ours": ours, "against": base, "n": len(shared), "level": float(level)}
        for metric in ("success", "spl"):
            a = np.array([float(mine[e][metric]) for e in shared])
            b = np.array([float(theirs[e][metric]) for e in shared])
            mean, lo, hi = _bootstrap(a - b, _cell_rng(seed, ours, base), n_boot, level)
            row[f"{metric}_diff"], row[f"{metric}_lo"], row[f"{metric}_hi"] = mean, lo, hi
            row[f"{metric}_significant"] = bool(lo > 0.0 or hi < 0.0)  # False for nan
        out.append(row)
    return out


def precision_recall(confusion: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-bin precision (diagonal / column sum) and recall (diagonal / row sum); nan where 0/0.

    Rows of `confusion` are the ground-truth bin, columns the predicted bin.
    """
    c = np.asarray(confusion, dtype=np.float64)
    if c.ndim != 2 or c.shape[0] != c.shape[1]:
        raise ValueError(f"confusion must be a square matrix, got shape {c.shape}")
    if not np.all(np.isfinite(c)) or np.any(c < 0):
        raise ValueError("confusion counts must be finite and >= 0")
    diag = np.diag(c)
    with np.errstate(invalid="ignore", divide="ignore"):
        precision = np.where(c.sum(axis=0) > 0, diag / c.sum(axis=0), np.nan)
        recall = np.where(c.sum(axis=1) > 0, diag / c.sum(axis=1), np.nan)
    return precision, recall


def _nanmean(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else math.nan


# ------------------------------------------------------------------------------- markdown

def _fmt(x: float | None, digits: int = 2) -> str:
    if x is None or not math.isfinite(float(x)):
        return DASH
    return f"{float(x):.{digits}f}"


def _fmt_signed(x: float) -> str:
    if not math.isfinite(float(x)):
        return DASH
    s = f"{float(x):+.2f}"
    return "+0.00" if s == "-0.00" else s


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def _cell(summary: dict, method: str, cat: str) -> dict | None:
    cell = summary.get("cells", {}).get(method, {}).get(cat)
    return cell if cell and cell.get("n", 0) > 0 else None


def table_ii_markdown(summary: dict, methods_order: list[str]) -> str:
    """The paper's table II (success / SPL per goal category and average), then the 95%
    intervals of each metric and the episode counts, as Markdown tables."""
    header = ["method", *CATEGORIES]
    pct = f"{round(100 * summary.get('level', 0.95))}%"

    def rows(render) -> list[list[str]]:
        out = []
        for m in methods_order:
            out.append([m] + [DASH if (c := _cell(summary, m, cat)) is None else render(c) for cat in CATEGORIES])
        return out

    both = rows(lambda c: f"{_fmt(c['success'])} / {_fmt(c['spl'])}")
    succ = rows(lambda c: f"{_fmt(c['success'])} [{_fmt(c['success_lo'])}, {_fmt(c['success_hi'])}]")
    spl = rows(lambda c: f"{_fmt(c['spl'])} [{_fmt(c['spl_lo'])}, {_fmt(c['spl_hi'])}]")
    counts = [[m] + [str((summary.get("cells", {}).get(m, {}).get(cat) or {}).get("n", 0)) for cat in CATEGORIES]
              for m in methods_order]
    return "\n\n".join([
        "**Success / SPL**", _table(header, both),
        f"**Success rate, mean [{pct} bootstrap interval]**", _table(header, succ),
        f"**SPL, mean [{pct} bootstrap interval]**", _table(header, spl),
        "**Episodes (n)**", _table(header, counts),
    ])


def differences_markdown(diffs: list[dict]) -> str:
    """Paired differences (ours - baseline) with intervals; '*' marks an interval excluding 0."""
    if not diffs:
        return "No paired comparisons."
    rows = []
    for d in diffs:
        cells = [f"{d['ours']} − {d['against']}", str(d["n"])]
        for metric in ("success", "spl"):
            text = f"{_fmt_signed(d[f'{metric}_diff'])} [{_fmt_signed(d[f'{metric}_lo'])}, " \
                   f"{_fmt_signed(d[f'{metric}_hi'])}]"
            cells.append(text + (" *" if d[f"{metric}_significant"] else ""))
        rows.append(cells)
    table = _table(["comparison", "shared episodes", "Δ success", "Δ SPL"], rows)
    pct = f"{round(100 * diffs[0].get('level', 0.95))}%"
    return table + f"\n\nAn asterisk marks a {pct} paired bootstrap interval that excludes 0."


def bin_labels(partition_m: Sequence[float]) -> list[str]:
    """'[0,1)', '[1,2)', ..., '[8,inf]' from a partition's upper edges (1, 2, 4, 8, inf)."""
    edges = (0.0, *validate_partition(partition_m))
    return [f"[{lo:g},inf]" if math.isinf(hi) else f"[{lo:g},{hi:g})" for lo, hi in itertools.pairwise(edges)]


def table_i_markdown(confusion: np.ndarray, partition_m: Sequence[float]) -> str:
    """The paper's table I: per-bin precision and recall of the distance prediction, and means
    over the bins where they are defined."""
    labels = bin_labels(partition_m)
    c = np.asarray(confusion)
    if c.shape != (len(labels), len(labels)):
        raise ValueError(f"confusion shape {c.shape} does not match the partition's {len(labels)} bins")
    precision, recall = precision_recall(c)
    support = np.asarray(c, dtype=np.float64).sum(axis=1)
    rows = [["precision", *(_fmt(v, 3) for v in precision), _fmt(_nanmean(precision), 3)],
            ["recall", *(_fmt(v, 3) for v in recall), _fmt(_nanmean(recall), 3)],
            ["GT cells", *(f"{int(v)}" for v in support), f"{int(support.sum())}"]]
    return _table(["", *labels, "mean"], rows)


def table_iii_markdown(rows: list[dict]) -> str:
    """The paper's table III (partition / regression ablation); None or nan shows '—'."""
    keys = ("variant", "partition", "mean_precision", "mean_recall", "success", "spl")
    out = []
    for r in rows:
        missing = [k for k in keys if k not in r]
        if missing:
            raise KeyError(f"table III row lacks {missing}: {r}")
        out.append([str(r["variant"]), DASH if r["partition"] is None else str(r["partition"]),
                    _fmt(r["mean_precision"], 3), _fmt(r["mean_recall"], 3), _fmt(r["success"]), _fmt(r["spl"])])
    return _table(["variant", "partition (m)", "mean precision", "mean recall", "success", "SPL"], out)


def timing_markdown(ms: dict[str, float], paper_ms: dict[str, float] | None = None) -> str:
    """The paper's table IV: milliseconds per step per module, ours beside the paper's.

    `paper_ms` defaults to PAPER_TIMING_MS. Without a "total", ours is the sum of our modules.
    """
    paper = PAPER_TIMING_MS if paper_ms is None else paper_ms
    modules = [*TIMING_MODULES, *(k for k in ms if k not in TIMING_MODULES and k != "total")]
    ours_total = ms.get("total")
    total_label = "total"
    if ours_total is None:
        parts = [float(ms[k]) for k in modules if k in ms]
        ours_total = sum(parts) if parts else None
        total_label = "total (sum of ours)"
    rows = [[k, _fmt(ms.get(k), 1), _fmt(paper.get(k), 1)] for k in modules]
    rows.append([total_label, _fmt(ours_total, 1), _fmt(paper.get("total"), 1)])
    note = "Paper: distance prediction on a GTX 1060; planning not reported." if paper_ms is None else ""
    return _table(["module", "ours (ms)", "paper (ms)"], rows) + (f"\n\n{note}" if note else "")


# --------------------------------------------------------------------------------- output

def to_jsonable(obj: Any) -> Any:
    """Converts numpy types, tuples and paths to JSON types; nan and inf become None."""
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (list, tuple, set)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, bool) or obj is None or isinstance(obj, (int, str)):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"cannot write {type(obj).__name__} to JSON: {obj!r}")


def write_report(out_dir: Path, records: Sequence[Mapping[str, Any]], summary: dict, diffs: list[dict],
                 extra_sections: dict[str, str] | None = None,
                 title: str = "ObjectNav evaluation", extra_results: Mapping[str, Any] | None = None) -> tuple[Path, Path]:
    """Writes out_dir/results.json (records, summary, diffs, then the `extra_results`
    entries) and out_dir/report.md (title, table II, paired differences, then each extra
    section). Returns (json path, md path)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path, md_path = out_dir / "results.json", out_dir / "report.md"
    payload = to_jsonable({"title": title, "records": list(records), "summary": summary, "diffs": diffs, **(extra_results or {})})
    json_path.write_text(json.dumps(payload, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    pct = f"{round(100 * summary.get('level', 0.95))}%"
    parts = [f"# {title}",
             f"## Table II: success rate and SPL per goal category\n\nIntervals: {pct} percentile bootstrap "
             f"over episodes ({summary.get('n_boot')} resamples, seed {summary.get('seed')}).\n\n"
             + table_ii_markdown(summary, list(summary.get("methods", []))),
             "## Paired differences\n\n" + differences_markdown(diffs)]
    parts += [f"## {name}\n\n{text.rstrip()}" for name, text in (extra_sections or {}).items()]
    md_path.write_text("\n\n".join(parts) + "\n", encoding="utf-8")
    return json_path, md_path
