"""`distnav table` (navigator/eval/table.py): rows of one suite scored by separate runs, joined
into one table II. The joined rows are the rows one run over all of them scores, their paired
differences are the evaluator's, and runs that are not one suite's are refused by name
before anything is written."""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import replace

import pytest
import torch

from model.export import ExportConfig, save_export
from model.network import DistanceUNet, UNetConfig
from navigator import cli
from navigator.agent.config import NavigatorConfig
from navigator.eval.episodes import SuiteConfig
from navigator.eval.evaluate import evaluate
from navigator.eval.runner import METHODS, EvalConfig
from navigator.eval.table import TableError, row_order, table

SUITE = SuiteConfig(world="small", split="val", first_house=2, num_houses=1, episodes_per_house=2, max_steps=14)


def export(folder, seed: int):
    torch.manual_seed(seed)
    net = DistanceUNet(UNetConfig(width=4))
    return str(save_export(net.eval(), folder, ExportConfig(network=net.config, partition_m=(1.0, 2.0, 4.0, 8.0, math.inf))))


def run(root, name: str, methods, semantics=("detector",), suite=SUITE, exp=None, predict_every=1):
    cfg = EvalConfig(export=exp or str(root / "export"), out=str(root / name), suite=suite, methods=tuple(methods),
                     semantics=tuple(semantics), figures=0, workers=1,
                     navigator=replace(NavigatorConfig(), predict_every_steps=predict_every))
    evaluate(cfg, progress=False)
    return root / name


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Three runs of one tiny suite with disjoint rows, and one run with all of them."""
    root = tmp_path_factory.mktemp("table")
    export(root / "export", 0)
    a = run(root, "a", ("RandomExp", "Ours-CF"))
    b = run(root, "b", ("Oracle",))
    c = run(root, "c", ("RandomExp",), semantics=("gt_map",))
    both = run(root, "all", ("RandomExp", "Ours-CF", "Oracle"))
    return root, [a, b, c], both


def key(r: dict) -> tuple:
    return r["method"], r["episode_id"]


def test_joined_rows_are_the_rows_of_one_run_over_all_of_them(runs, tmp_path):
    root, (a, b, c), both = runs
    res = table([a, b, c], tmp_path / "t")
    assert res["summary"]["methods"] == ["RandomExp", "Ours-CF", "Oracle", "RandomExp-GT"]
    one = {key(r): r for r in json.loads((both / "results.json").read_text())["records"]}
    joined = {key(r): r for r in res["records"]}
    assert len(joined) == 4 * 2 and set(one) <= set(joined)
    for k, r in one.items():  # each row depends on its episode and row alone
        assert (joined[k]["success"], joined[k]["spl"], joined[k]["steps"]) == (r["success"], r["spl"], r["steps"])
    # each row's numbers and the paired differences are those the evaluator reported
    own = json.loads((both / "results.json").read_text())
    for row in ("RandomExp", "Ours-CF", "Oracle"):
        assert res["summary"]["cells"][row]["average"] == pytest.approx(own["summary"]["cells"][row]["average"], nan_ok=True)
    pairs = {(d["ours"], d["against"]): d for d in res["diffs"]}
    for d in own["diffs"]:
        assert pairs[(d["ours"], d["against"])]["spl_diff"] == pytest.approx(d["spl_diff"])
    assert ("Ours-CF", "Oracle") in pairs and not any(k[0] == "Ours-CF-GT" for k in pairs)  # rows absent: no pair
    md = (tmp_path / "t" / "report.md").read_text()
    assert "| RandomExp-GT |" in md and f"`{a}`: RandomExp, Ours-CF" in md and f"`{c}`: RandomExp-GT (no learned model)" in md


def test_the_cli_writes_report_results_and_config(runs, tmp_path, capsys):
    _, (a, b, _), _ = runs
    cli.main(["table", str(a), str(b), "--out", str(tmp_path / "cli")])
    assert (tmp_path / "cli" / "report.md").read_text() in capsys.readouterr().out
    assert json.loads((tmp_path / "cli" / "results.json").read_text())["joined_from"] == [str(a), str(b)]
    assert (tmp_path / "cli" / "config.yaml").is_file()
    with pytest.raises(SystemExit):  # not empty: refused without --overwrite
        cli.main(["table", str(a), str(b), "--out", str(tmp_path / "cli")])
    assert "--overwrite" in capsys.readouterr().err
    cli.main(["table", str(a), str(b), "--out", str(tmp_path / "cli"), "--overwrite"])


def test_a_row_in_two_runs_is_refused_naming_it(runs, tmp_path):
    _, (a, _, _), both = runs
    with pytest.raises(TableError, match=f"row RandomExp is in both {a} and {both}"):
        table([a, both], tmp_path / "t")
    assert not (tmp_path / "t").exists()


def test_runs_of_other_episodes_or_settings_are_refused(runs, tmp_path):
    root, (a, _, _), _ = runs
    other_house = run(root, "other_house", ("Oracle",), suite=SuiteConfig(**{**SUITE.__dict__, "first_house": 3}))
    with pytest.raises(TableError, match="hold other episodes"):
        table([a, other_house], tmp_path / "t")
    fewer_steps = run(root, "fewer_steps", ("Oracle",), suite=SuiteConfig(**{**SUITE.__dict__, "max_steps": 10}))
    with pytest.raises(TableError, match="max_steps"):
        table([a, fewer_steps], tmp_path / "t")
    assert not (tmp_path / "t").exists()


def test_baseline_runs_join_at_any_prediction_interval_the_distance_rows_must_agree(runs, tmp_path):
    from navigator.eval.records import reads_distance

    assert [m for m in METHODS if reads_distance(m)] == ["Ours-PP", "Ours-CF", "Ours-DEF", "Oracle", "Ours-DEF-oracle", "SSCExp"]
    root, (a, b, c), _ = runs  # made at a prediction every step
    base3 = run(root, "base_pe3", ("RandomExp",), semantics=("gt_map",), predict_every=3)
    # RandomExp reads no distance: its records are the same at any interval
    rec = {key(r): (r["success"], r["spl"], r["steps"]) for r in json.loads((base3 / "results.json").read_text())["records"]}
    assert rec == {key(r): (r["success"], r["spl"], r["steps"]) for r in json.loads((c / "results.json").read_text())["records"]}
    # so a baselines-only run joins runs of distance rows made at another interval, first or not
    ours3 = run(root, "ours_pe3", ("Oracle",), predict_every=3)
    for order in ([base3, ours3], [ours3, base3]):
        assert set(table(order, tmp_path / "ok", overwrite=True)["summary"]["methods"]) == {"Oracle", "RandomExp-GT"}
    md = (tmp_path / "ok" / "report.md").read_text()
    assert "the rows with a distance source: prediction every 3 step(s)" in md
    # and so does a baselines-only run at another interval beside a distance run at the first
    assert "RandomExp-GT" in table([b, base3], tmp_path / "ok2")["summary"]["methods"]
    # two runs of distance rows at other intervals are refused, naming the setting, whatever stands first
    for order in ([a, ours3], [base3, a, ours3], [c, ours3, a]):
        with pytest.raises(TableError, match="predict_every_steps"):
            table(order, tmp_path / "t")
    assert not (tmp_path / "t").exists()


def test_some_methods_of_a_run_join_a_new_run_of_its_other_rows(runs, tmp_path):
    root, (a, _, _), _ = runs  # a: RandomExp and Ours-CF, a prediction every step
    cf3 = run(root, "cf_pe3", ("Ours-CF",), predict_every=3)
    with pytest.raises(TableError):  # the whole run: Ours-CF twice, at two intervals
        table([a, cf3], tmp_path / "t")
    res = table([f"{a}:RandomExp", cf3], tmp_path / "t")
    assert res["summary"]["methods"] == ["RandomExp", "Ours-CF"]
    old = {key(r): r for r in json.loads((a / "results.json").read_text())["records"]}
    new = {key(r): r for r in json.loads((cf3 / "results.json").read_text())["records"]}
    assert len(res["records"]) == 2 * 2
    for r in res["records"]:  # each row's records are its own run's
        src = (old if r["method"] == "RandomExp" else new)[key(r)]
        assert (r["success"], r["spl"], r["steps"]) == (src["success"], src["spl"], src["steps"])
    md = (tmp_path / "t" / "report.md").read_text()
    assert f"`{a}`: RandomExp (no learned model)" in md and "prediction every 3 step(s)" in md
    # a method the run did not score is named
    with pytest.raises(TableError, match="not \\['Oracle'\\]"):
        table([f"{a}:Oracle", cf3], tmp_path / "t2")
    assert not (tmp_path / "t2").exists()


def test_ours_rows_of_other_weights_are_refused(runs, tmp_path):
    root, (a, _, _), _ = runs
    other = run(root, "other_export", ("Ours-PP",), exp=export(root / "export_other", 1))
    with pytest.raises(TableError, match="distance export differs"):
        table([a, other], tmp_path / "t")
    # the same files under another folder are the same model
    shutil.copytree(root / "export", root / "export_copy")
    same = run(root, "same_weights", ("Ours-PP",), exp=str(root / "export_copy"))
    assert "Ours-PP" in table([a, same], tmp_path / "t")["summary"]["methods"]


def test_an_out_that_is_a_run_is_refused(runs):
    _, (a, b, _), _ = runs
    with pytest.raises(TableError, match="is one of the runs"):
        table([a, b], b)


def test_rows_come_in_the_papers_order_detector_first():
    got = row_order({"Oracle", "Ours-CF-GT", "SemExp", "Ours-CF", "RandomExp-GT", "Ours-DEF-oracle", "Ours-DEF", "RandomExp"})
    assert got == ["RandomExp", "SemExp", "Ours-CF", "Ours-DEF", "Ours-DEF-oracle", "Oracle", "RandomExp-GT", "Ours-CF-GT"]
