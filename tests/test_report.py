"""Tests of navigator.eval.report: bootstrap statistics, summaries, paired differences, tables."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from navigator.eval.report import (
    PAPER_TIMING_MS,
    bin_labels,
    bootstrap_ci,
    differences_markdown,
    paired_bootstrap_diff,
    paired_differences,
    precision_recall,
    summarize,
    table_i_markdown,
    table_ii_markdown,
    table_iii_markdown,
    timing_markdown,
    write_report,
)

INF = math.inf


def rec(method, eid, goal, success, spl, steps):
    return {"method": method, "episode_id": eid, "goal": goal, "house_seed": 1_100_000 + eid,
            "success": success, "spl": spl, "steps": steps, "path_m": 10.0, "geodesic_m": 5.0, "seconds": 1.0}


@pytest.fixture
def records():
    return [
        rec("A", 0, "chair", True, 0.5, 100),
        rec("A", 1, "chair", False, 0.0, 500),
        rec("A", 2, "bed", True, 1.0, 50),
        rec("A", 3, "tv", True, 0.25, 80),
        rec("B", 0, "chair", False, 0.0, 500),
        rec("B", 1, "chair", True, 0.8, 120),
        rec("B", 2, "bed", False, 0.0, 500),
        rec("B", 5, "toilet", True, 0.4, 200),
    ]


def table_rows(md: str, caption: str) -> dict[str, list[str]]:
    """The body rows (by first cell) of the Markdown table that follows `caption`."""
    block = md.split(caption, 1)[1].strip().split("\n\n", 1)[0]
    rows = {}
    for line in block.splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        rows[cells[0]] = cells[1:]
    return rows


# ------------------------------------------------------------------------------ bootstrap

def test_bootstrap_constant_is_degenerate():
    mean, lo, hi = bootstrap_ci(np.full(50, 0.7), np.random.default_rng(1))
    assert lo == hi
    assert mean == pytest.approx(0.7, abs=1e-12) and lo == pytest.approx(0.7, abs=1e-12)


def test_bootstrap_empty_and_invalid():
    assert all(math.isnan(v) for v in bootstrap_ci([], np.random.default_rng(0)))
    with pytest.raises(ValueError):
        bootstrap_ci([0.1, math.nan], np.random.default_rng(0))
    with pytest.raises(ValueError):
        bootstrap_ci([0.1, 0.2], np.random.default_rng(0), level=1.5)


def test_bootstrap_bernoulli_interval_width_and_coverage():
    rng = np.random.default_rng(12345)
    x = rng.random(200) < 0.3
    mean, lo, hi = bootstrap_ci(x, np.random.default_rng(7))
    assert mean == pytest.approx(x.mean())
    assert lo <= 0.3 <= hi
    normal_width = 2 * 1.96 * math.sqrt(0.3 * 0.7 / 200)
    assert abs((hi - lo) - normal_width) < 0.3 * normal_width
    # Coverage over many samples is near the nominal 95%.
    boot_rng = np.random.default_rng(8)
    hits = 0
    for _ in range(200):
        _, lo, hi = bootstrap_ci(rng.random(200) < 0.3, boot_rng, n_boot=500)
        hits += lo <= 0.3 <= hi
    assert 0.88 <= hits / 200 <= 0.99


def test_bootstrap_large_sample_in_chunks():
    x = np.random.default_rng(2).random(5000) < 0.3  # 2000 x 5000 draws: several chunks
    mean, lo, hi = bootstrap_ci(x, np.random.default_rng(0))
    width = 2 * 1.96 * math.sqrt(mean * (1 - mean) / 5000)
    assert lo < mean < hi and abs((hi - lo) - width) < 0.2 * width


def test_bootstrap_is_deterministic_per_seed():
    x = np.random.default_rng(0).random(40)
    r1 = bootstrap_ci(x, np.random.default_rng(3))
    r2 = bootstrap_ci(x, np.random.default_rng(3))
    r3 = bootstrap_ci(x, np.random.default_rng(4))
    assert r1 == r2
    assert r1[1:] != r3[1:] and r1[0] == r3[0]


def test_paired_diff_identical_is_exactly_zero():
    a = np.random.default_rng(0).random(30)
    assert paired_bootstrap_diff(a, a.copy(), np.random.default_rng(0)) == (0.0, 0.0, 0.0)


def test_paired_diff_known_shift_uses_pairing():
    rng = np.random.default_rng(5)
    base = rng.normal(0.0, 5.0, 200)  # large between-episode spread
    a = base + 0.3 + rng.normal(0.0, 0.1, 200)
    mean, lo, hi = paired_bootstrap_diff(a, base, np.random.default_rng(1))
    assert mean == pytest.approx(np.mean(a - base))
    assert lo < 0.3 < hi
    assert hi - lo < 0.1  # an unpaired interval would be about 2 m wide
    shift = paired_bootstrap_diff(base, base + 0.2, np.random.default_rng(1))
    assert shift == pytest.approx((-0.2, -0.2, -0.2), abs=1e-9)


def test_paired_diff_length_mismatch_names_lengths():
    with pytest.raises(ValueError, match=r"len\(a\)=3.*len\(b\)=2"):
        paired_bootstrap_diff([1, 2, 3], [1, 2], np.random.default_rng(0))


# ------------------------------------------------------------------------------ summaries

def test_summarize_by_hand(records):
    s = summarize(records, n_boot=300)
    assert s["methods"] == ["A", "B"]
    a = s["cells"]["A"]
    assert a["chair"]["n"] == 2 and a["chair"]["success"] == 0.5 and a["chair"]["spl"] == 0.25
    assert a["chair"]["steps"] == 300.0
    assert a["bed"]["n"] == 1 and a["bed"]["success_lo"] == a["bed"]["success_hi"] == 1.0
    assert a["couch"]["n"] == 0 and math.isnan(a["couch"]["success"]) and math.isnan(a["couch"]["steps"])
    avg = a["average"]
    assert avg["n"] == 4 and avg["success"] == 0.75 and avg["spl"] == pytest.approx(0.4375)
    assert avg["steps"] == pytest.approx(182.5)
    assert 0.0 <= avg["success_lo"] <= 0.75 <= avg["success_hi"] <= 1.0
    b = s["cells"]["B"]
    assert b["toilet"]["n"] == 1 and b["toilet"]["spl"] == 0.4 and b["average"]["success"] == 0.5


def test_summarize_deterministic_and_independent_of_other_methods(records):
    s1 = summarize(records, seed=3, n_boot=300)
    s2 = summarize(records, seed=3, n_boot=300)
    only_a = summarize(records, methods=["A"], seed=3, n_boot=300)
    other = summarize(records, seed=4, n_boot=300)
    assert json.dumps(s1) == json.dumps(s2)  # nan-safe equality
    assert only_a["cells"]["A"]["average"] == s1["cells"]["A"]["average"]
    assert other["cells"]["A"]["average"]["spl_lo"] != s1["cells"]["A"]["average"]["spl_lo"] or \
        other["cells"]["A"]["average"]["spl_hi"] != s1["cells"]["A"]["average"]["spl_hi"]
    missing = summarize(records, methods=["A", "Oracle"], n_boot=50)
    assert missing["cells"]["Oracle"]["average"]["n"] == 0


def test_summarize_rejects_bad_records(records):
    with pytest.raises(ValueError, match="goal"):
        summarize([rec("A", 0, "sofa", True, 0.5, 10)])
    with pytest.raises(ValueError, match="without success"):
        summarize([rec("A", 0, "chair", False, 0.5, 10)])


def test_paired_differences_by_hand(records):
    (d,) = paired_differences(records, "A", ["B"], n_boot=500)
    assert d["ours"] == "A" and d["against"] == "B" and d["n"] == 3  # episodes 0, 1, 2
    assert d["success_diff"] == pytest.approx(1 / 3)
    assert d["spl_diff"] == pytest.approx(0.7 / 3)
    assert -1.0 <= d["success_lo"] <= d["success_diff"] <= d["success_hi"] <= 1.0
    assert d["success_significant"] is False
    assert paired_differences(records, "A", ["B"], n_boot=500) == [d]
    with pytest.raises(ValueError, match="Oracle"):
        paired_differences(records, "A", ["Oracle"])
    with pytest.raises(ValueError, match="Nobody"):
        paired_differences(records, "Nobody", ["A"])


def test_paired_differences_significant():
    recs = [rec("Ours", i, "bed", True, 0.6, 50) for i in range(30)]
    recs += [rec("Rand", i, "bed", i % 5 == 0, 0.3 if i % 5 == 0 else 0.0, 400) for i in range(30)]
    (d,) = paired_differences(recs, "Ours", ["Rand"], n_boot=500)
    assert d["success_diff"] == pytest.approx(0.8) and d["success_significant"] is True
    assert d["spl_lo"] > 0 and d["spl_significant"] is True
    md = differences_markdown([d])
    assert "Ours − Rand" in md and "+0.80 [" in md and "] *" in md


# --------------------------------------------------------------------------------- tables

def test_precision_recall_by_hand():
    c = np.array([[5, 1, 0], [2, 3, 1], [0, 0, 0]])
    p, r = precision_recall(c)
    np.testing.assert_allclose(p, [5 / 7, 3 / 4, 0.0])
    np.testing.assert_allclose(r[:2], [5 / 6, 0.5])
    assert math.isnan(r[2])
    md = table_i_markdown(c, (1, 2, INF))
    rows = table_rows("\n\nT\n\n" + md, "T")
    assert rows["precision"] == ["0.714", "0.750", "0.000", f"{(5 / 7 + 0.75) / 3:.3f}"]
    assert rows["recall"] == ["0.833", "0.500", "—", "0.667"]  # mean over defined bins only
    assert rows["GT cells"] == ["6", "6", "0", "12"]
    assert "[0,1)" in md and "[1,2)" in md and "[2,inf]" in md


def test_precision_nan_column_and_labels():
    p, r = precision_recall(np.array([[1, 0, 0], [1, 0, 0], [0, 0, 2]]))
    assert math.isnan(p[1]) and p[0] == 0.5 and p[2] == 1.0
    np.testing.assert_allclose(r, [1.0, 0.0, 1.0])
    assert bin_labels((1, 2, 4, 8, INF)) == ["[0,1)", "[1,2)", "[2,4)", "[4,8)", "[8,inf]"]
    assert bin_labels((0.5, 2.0, INF)) == ["[0,0.5)", "[0.5,2)", "[2,inf]"]
    with pytest.raises(ValueError):
        table_i_markdown(np.eye(3), (1, 2, 4, INF))
    with pytest.raises(ValueError):
        precision_recall(np.ones((2, 3)))


def test_table_ii_markdown(records):
    s = summarize(records, n_boot=300)
    md = table_ii_markdown(s, ["B", "A", "Oracle"])
    both = table_rows(md, "**Success / SPL**")
    assert list(both) == ["B", "A", "Oracle"]
    assert both["A"] == ["0.50 / 0.25", "—", "—", "1.00 / 1.00", "—", "1.00 / 0.25", "0.75 / 0.44"]
    assert both["Oracle"] == ["—"] * 7
    succ = table_rows(md, "**Success rate, mean [95% bootstrap interval]**")
    assert succ["A"][3] == "1.00 [1.00, 1.00]"
    avg = s["cells"]["A"]["average"]
    assert succ["A"][6] == f"0.75 [{avg['success_lo']:.2f}, {avg['success_hi']:.2f}]"
    spl = table_rows(md, "**SPL, mean [95% bootstrap interval]**")
    assert spl["B"][4] == "0.40 [0.40, 0.40]"
    counts = table_rows(md, "**Episodes (n)**")
    assert counts["A"] == ["2", "0", "0", "1", "0", "1", "4"] and counts["Oracle"] == ["0"] * 7


def test_table_iii_and_timing():
    md = table_iii_markdown([
        {"variant": "CE", "partition": "1,2,4,8,inf", "mean_precision": 0.254, "mean_recall": 0.2781,
         "success": 0.4, "spl": None},
        {"variant": "regression", "partition": None, "mean_precision": math.nan, "mean_recall": None,
         "success": 0.356, "spl": 0.2},
    ])
    rows = table_rows("\n\nT\n\n" + md, "T")
    assert rows["CE"] == ["1,2,4,8,inf", "0.254", "0.278", "0.40", "—"]
    assert rows["regression"] == ["—", "—", "—", "0.36", "0.20"]
    with pytest.raises(KeyError, match="spl"):
        table_iii_markdown([{"variant": "x", "partition": "1", "mean_precision": 0, "mean_recall": 0, "success": 0}])

    t = table_rows("\n\nT\n\n" + timing_markdown({"semantic mapping": 10.0, "distance prediction": 1.24,
                                                    "goal selection": 3.0, "planning": 5.0, "total": 19.3}), "T")
    assert t["semantic mapping"] == ["10.0", "31.9"] and t["distance prediction"] == ["1.2", "2.7"]
    assert t["goal selection"] == ["3.0", "54.6"] and t["planning"] == ["5.0", "—"]
    assert t["total"] == ["19.3", "89.2"]
    assert "planning" not in PAPER_TIMING_MS
    t2 = table_rows("\n\nT\n\n" + timing_markdown({"semantic mapping": 10, "planning": 5}, paper_ms={}), "T")
    assert t2["total (sum of ours)"] == ["15.0", "—"] and t2["goal selection"] == ["—", "—"]


# --------------------------------------------------------------------------------- output

def test_write_report_json_round_trip(tmp_path, records):
    recs = records + [{**rec("A", 9, "couch", np.bool_(True), np.float64(0.5), np.int64(30)),
                       "seconds": np.float32(2.5)}]
    s = summarize(recs, n_boot=200)
    diffs = paired_differences(recs, "A", ["B"], n_boot=200)
    jpath, mpath = write_report(tmp_path / "out", recs, s, diffs,
                                extra_sections={"Timing": timing_markdown({"planning": 4.0})}, title="Test eval")
    text = jpath.read_text()
    assert "NaN" not in text and "Infinity" not in text

    def refuse(token):
        raise AssertionError(f"non-standard JSON constant {token}")

    data = json.loads(text, parse_constant=refuse)
    assert len(data["records"]) == 9 and data["records"][-1]["success"] is True
    assert data["records"][-1]["steps"] == 30 and data["records"][-1]["seconds"] == 2.5
    assert data["summary"]["cells"]["A"]["potted plant"]["success"] is None
    assert data["summary"]["cells"]["A"]["average"]["n"] == 5
    assert data["diffs"][0]["n"] == 3
    md = mpath.read_text()
    assert md.startswith("# Test eval\n")
    assert md.index("## Table II") < md.index("## Paired differences") < md.index("## Timing\n\n| module")
    assert "| A | 0.50 / 0.25 | 1.00 / 0.50 |" in md
