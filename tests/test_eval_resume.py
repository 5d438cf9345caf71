"""A resumable, mergeable evaluator (navigator/eval/evaluate.py, records.py, rundir.py,
backends.py, merge.py): a SIGKILLed `python -m navigator.eval.evaluate` resumes to the
records of an uninterrupted run; a torn last line is dropped; other settings are refused
and --overwrite replaces only the run's files; a bad argument touches nothing; episode ids
are unique across suites; `distnav merge` of disjoint runs is the run over their union.

Tiny suites: validation houses, one episode per house, 15 steps, RandomExp and Ours-CF with
an untrained 4-channel UNet (so that table I and IV are in the records), one worker."""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from model.precision import cpu_bf16_is_native
from navigator import cli
from navigator.eval.episodes import SuiteConfig, make_episodes
from navigator.eval.evaluate import evaluate, main, prepare
from navigator.eval.merge import MergeError, merge
from navigator.eval.records import (
    RECORDS_FILE,
    RecordsFileError,
    decode_result,
    encode_result,
    read_records,
)
from navigator.eval.rundir import OutDirConflict, OutDirLocked
from navigator.eval.runner import EpisodeResult, EvalConfig, episode_seed

REPO = Path(__file__).resolve().parents[1]
PARTITION = (1.0, 2.0, 4.0, 8.0, math.inf)


@pytest.fixture(scope="module")
def export(tmp_path_factory) -> Path:
    import torch

    from model.export import ExportConfig, save_export
    from model.network import DistanceUNet, UNetConfig

    torch.manual_seed(0)
    net = DistanceUNet(UNetConfig(width=4))
    folder = tmp_path_factory.mktemp("resume_export") / "tiny"
    save_export(net.eval(), folder, ExportConfig(network=net.config, partition_m=PARTITION))
    return folder


def config(export: Path, out: Path, first_house: int = 0, houses: int = 2, **kw) -> EvalConfig:
    suite = SuiteConfig(world="small", split="val", first_house=first_house, num_houses=houses, episodes_per_house=1,
                        max_steps=kw.pop("max_steps", 15))
    return EvalConfig(export=str(export), out=str(out), suite=suite, methods=kw.pop("methods", ("RandomExp", "Ours-CF")),
                      semantics=("detector",), workers=1, figures=0, **kw)


def argv(cfg: EvalConfig) -> list[str]:
    """The command line of `cfg` (what config() sets; the rest are the defaults)."""
    s = cfg.suite
    return ["--export", cfg.export, "--out", cfg.out, "--world", s.world, "--split", s.split, "--first-house", str(s.first_house),
            "--houses", str(s.num_houses), "--episodes-per-house", str(s.episodes_per_house), "--max-steps", str(s.max_steps),
            "--methods", *cfg.methods, "--semantics", *cfg.semantics, "--figures", str(cfg.figures),
            "--workers", str(cfg.workers)]


@pytest.fixture(scope="module")
def reference(export, tmp_path_factory) -> EvalConfig:
    """An uninterrupted run over val houses 0 and 1: 4 episode runs."""
    cfg = config(export, tmp_path_factory.mktemp("reference") / "run")
    evaluate(cfg, progress=False)
    return cfg


def results(out) -> dict:
    return json.loads((Path(out) / "results.json").read_text())


def untimed(records: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "seconds"} for r in records]


def sections(out) -> dict[str, str]:
    """report.md by section; Setup without its command and runs lines, no table IV (timing)."""
    parts = (Path(out) / "report.md").read_text().split("\n## ")
    out_ = {p.split("\n", 1)[0]: p for p in parts[1:] if not p.startswith("Timing")}
    out_["Setup"] = "\n".join(line for line in out_["Setup"].splitlines() if not line.startswith(("- command", "- 4 episode runs")))
    return out_


def same_results(a, b) -> None:
    ra, rb = results(a), results(b)
    assert untimed(ra["records"]) == untimed(rb["records"])
    assert ra["summary"] == rb["summary"] and ra["diffs"] == rb["diffs"]
    assert sections(a) == sections(b)


def snapshot(folder: Path) -> dict[str, tuple[bytes, int]]:
    return {str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(folder.rglob("*")) if p.is_file()}


def episode_lines(out) -> list[dict]:
    lines = (Path(out) / RECORDS_FILE).read_text().splitlines()
    return [json.loads(x) for x in lines if json.loads(x)["kind"] == "episode"]


def copy_run(cfg: EvalConfig, to: Path) -> EvalConfig:
    shutil.copytree(cfg.out, to)
    return replace(cfg, out=str(to))


# -- a real kill ----------------------------------------------------------------------------
CHILD = """
import runpy, sys, time
from navigator.eval import records
append = records.RecordsWriter.append
def append_then_hang(self, result):
    append(self, result)
    time.sleep(600)  # the parent test SIGKILLs this process here
records.RecordsWriter.append = append_then_hang
sys.argv = ["navigator/eval/evaluate.py", *sys.argv[1:]]
runpy.run_module("navigator.eval.evaluate", run_name="__main__", alter_sys=True)  # = python -m navigator.eval.evaluate
"""


def children(pid: int) -> set[int]:
    out = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.add(int(stat.parent.name))
    return out


def wait_for(cond, timeout_s: float, what: str) -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout_s:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.05)


def test_a_sigkilled_evaluator_resumes_to_the_records_of_an_uninterrupted_run(reference, tmp_path, capsys):
    """`python -m navigator.eval.evaluate --workers 2`, SIGKILLed once its records file has
    a line (it hangs right after that append, so the kill is never too late); its worker
    processes exit by themselves; a rerun with the same settings (1 worker: how it runs is
    not part of the settings) runs the 3 missing runs and ends with the records, summary,
    differences and report of the uninterrupted run."""
    cfg = replace(reference, out=str(tmp_path / "killed"))
    records = Path(cfg.out) / RECORDS_FILE
    proc = subprocess.Popen([sys.executable, "-c", CHILD, *argv(replace(cfg, workers=2))], cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        wait_for(lambda: records.is_file() and records.read_bytes().count(b"\n") >= 2 or proc.poll() is not None, 240,
                 "the first episode line")
        assert proc.poll() is None, proc.stderr.read().decode()[-3000:]
        workers = children(proc.pid)
        os.kill(proc.pid, signal.SIGKILL)  # the main process only: its workers must notice alone
        proc.wait(30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.stderr.close()
    assert len(episode_lines(cfg.out)) == 1 and not (Path(cfg.out) / "results.json").exists()
    assert len(workers - {proc.pid}) >= 2  # the pool's processes (and its resource tracker)
    wait_for(lambda: not any(Path(f"/proc/{w}").exists() and "Z" not in Path(f"/proc/{w}/stat").read_text().split()[2]
                             for w in workers), 10, "the orphaned workers to exit (PR_SET_PDEATHSIG)")
    res = evaluate(cfg, progress=False)
    assert "resuming" in capsys.readouterr().err and len(res["records"]) == 4
    lines = episode_lines(cfg.out)
    assert len(lines) == 4 and len({(x["record"]["method"], x["record"]["episode_id"]) for x in lines}) == 4
    same_results(cfg.out, reference.out)
    assert "4 episode runs: 3 timed, in" in (Path(cfg.out) / "report.md").read_text()  # the killed session's run is not


def test_a_torn_last_line_is_dropped_with_a_message_and_run_again(reference, tmp_path, capsys):
    cfg = copy_run(reference, tmp_path / "torn")
    path = Path(cfg.out) / RECORDS_FILE
    lines = path.read_bytes().splitlines(keepends=True)
    assert b'"kind":"session"' in lines[-1] and b'"kind":"episode"' in lines[-2]
    assert json.loads(lines[-1])["network_bf16"] is cpu_bf16_is_native()  # the precision the networks ran in here
    torn = lines[-2][: len(lines[-2]) // 2]
    path.write_bytes(b"".join(lines[:-2]) + torn)  # killed in the middle of writing the 4th run
    log = read_records(path)
    assert len(log.results) == 3 and log.torn_bytes > 0 and "torn last line" in capsys.readouterr().err
    evaluate(cfg, progress=False)
    assert "torn last line" in capsys.readouterr().err
    assert len(episode_lines(cfg.out)) == 4
    same_results(cfg.out, reference.out)
    # damage anywhere else is an error naming the file and the line, and nothing is written
    lines = path.read_bytes().split(b"\n")
    lines[2] = lines[2][:-5]
    path.write_bytes(b"\n".join(lines))
    before = snapshot(Path(cfg.out))
    with pytest.raises(RecordsFileError, match=rf"{path}, line 3: not JSON"):
        evaluate(cfg, progress=False)
    assert snapshot(Path(cfg.out)) == before


def test_records_lines_round_trip_and_duplicates_are_refused(tmp_path):
    r = EpisodeResult({"method": "Ours-CF", "episode_id": 100000300, "goal": "tv", "success": True, "spl": 0.5, "steps": 7},
                      "data/x", np.arange(25).reshape(5, 5), {"Ours-CF:steps": 7.0, "Ours-CF:wall": 12.5})
    back = decode_result(json.loads(encode_result(r)), "here")
    assert back.record == r.record and back.key == ("Ours-CF", 100000300) and back.timing_ms == r.timing_ms
    np.testing.assert_array_equal(back.confusion, r.confusion)
    with pytest.raises(RecordsFileError, match="here: not an episode run"):
        decode_result({"kind": "episode", "record": {"method": "x"}}, "here")
    path = tmp_path / RECORDS_FILE
    head = json.dumps({"kind": "run", "format": "distnav-eval-records", "version": 1, "identity": {}})
    path.write_text("\n".join([head, encode_result(r), encode_result(r)]) + "\n")
    with pytest.raises(RecordsFileError, match=r"line 3: Ours-CF on episode 100000300 again \(first on line 2\)"):
        read_records(path)
    path.write_text(encode_result(r) + "\n")
    with pytest.raises(RecordsFileError, match="line 1: not the identity"):
        read_records(path)


# -- refusals -------------------------------------------------------------------------------
def test_other_settings_are_refused_naming_them_and_overwrite_replaces_only_the_run(reference, tmp_path, capsys):
    cfg = copy_run(reference, tmp_path / "run")
    out = Path(cfg.out)
    (out / "notes.txt").write_text("mine")
    before = snapshot(out)
    other = replace(cfg, suite=replace(cfg.suite, max_steps=16, num_houses=1))
    with pytest.raises(OutDirConflict, match=r"settings\.suite\.num_houses: 2 -> 1; settings\.suite\.max_steps: 15 -> 16"):
        evaluate(other, progress=False)
    with pytest.raises(SystemExit) as e:  # the command line says the same, and writes nothing either
        main(argv(other))
    assert e.value.code == 2 and "settings.suite.max_steps: 15 -> 16" in capsys.readouterr().err
    assert snapshot(out) == before
    evaluate(other, progress=False, overwrite=True)
    assert "removed episodes.json, records.jsonl, results.json, report.md" in capsys.readouterr().err
    assert (out / "notes.txt").read_text() == "mine"  # not a run file
    assert len(results(out)["records"]) == 2 and read_records(out / RECORDS_FILE).identity["settings"]["suite"]["max_steps"] == 16
    # the files of an older evaluator (no records file) are another run's too
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    (legacy / "results.json").write_text("{}")
    (legacy / "report.md").write_text("# old")
    with pytest.raises(OutDirConflict, match=r"not empty \(results.json, report.md\) and holds no records.jsonl"):
        evaluate(replace(cfg, out=str(legacy)), progress=False)
    assert sorted(p.name for p in legacy.iterdir()) == ["report.md", "results.json"]


def test_an_unknown_figure_episode_leaves_an_existing_out_untouched(reference, tmp_path, capsys):
    cfg = copy_run(reference, tmp_path / "run")
    before = snapshot(Path(cfg.out))
    with pytest.raises(ValueError, match=r"figure episodes \[99\] are not in the suite.* 100000000, 100000100"):
        evaluate(replace(cfg, figure_episodes=(99,)), progress=False)
    with pytest.raises(SystemExit):
        main([*argv(cfg), "--figure-episodes", "99", "--overwrite"])  # not even with --overwrite
    assert "figure episodes [99]" in capsys.readouterr().err
    assert snapshot(Path(cfg.out)) == before
    with pytest.raises(FileNotFoundError, match="missing"):  # a bad ablation export: checked before any write
        evaluate(replace(cfg, ablation=(str(tmp_path / "missing"),)), progress=False, overwrite=True)
    assert snapshot(Path(cfg.out)) == before


def test_a_second_evaluator_into_the_same_out_fails_at_once(export, tmp_path):
    cfg = config(export, tmp_path / "run", houses=1, methods=("RandomExp",))
    plan = prepare(cfg)
    try:
        with pytest.raises(OutDirLocked, match=rf"{cfg.out} is in use by another evaluation"):
            prepare(cfg)
    finally:
        plan.close()
    plan = prepare(cfg)  # released: the same run goes on
    plan.close()


# -- ids and merge --------------------------------------------------------------------------
def test_episode_ids_are_unique_across_suites_and_house_ranges_compose():
    both = make_episodes(SuiteConfig(world="small", split="val", num_houses=2, episodes_per_house=2))
    first = make_episodes(SuiteConfig(world="small", split="val", first_house=0, num_houses=1, episodes_per_house=2))
    second = make_episodes(SuiteConfig(world="small", split="val", first_house=1, num_houses=1, episodes_per_house=2))
    assert first + second == both  # a house's episodes do not depend on the suite's other houses
    assert [e.episode_id for e in both] == [100000000, 100000001, 100000100, 100000101]
    test = make_episodes(SuiteConfig(world="small", split="test", num_houses=1, episodes_per_house=2))
    assert not {e.episode_id for e in test} & {e.episode_id for e in both}
    assert episode_seed(first[0], "RandomExp") != episode_seed(second[0], "RandomExp")
    with pytest.raises(ValueError, match=r"episodes_per_house \(--episodes-per-house\) must be <= 100"):
        SuiteConfig(world="small", episodes_per_house=101)


def test_merge_of_disjoint_runs_is_the_run_over_both_and_refuses_what_does_not_fit(reference, export, tmp_path, capsys):
    a, b = config(export, tmp_path / "h0", 0, 1), config(export, tmp_path / "h1", 1, 1)
    for cfg in (a, b):
        evaluate(cfg, progress=False)
    merged = tmp_path / "merged"
    cli.main(["merge", a.out, b.out, "--out", str(merged)])
    capsys.readouterr()
    same_results(merged, reference.out)  # records, table II, differences, table I
    m = results(merged)
    assert m["merged_from"] == [a.out, b.out] and m["timing_ms"]["total"] > 0 and (merged / "config.yaml").is_file()
    md = (merged / "report.md").read_text()
    assert "## Timing (table IV)" in md and "## Distance prediction during navigation (table I)" in md
    # merged records merge again (here with nothing: an empty folder is fine)
    assert len(merge([merged], tmp_path / "again")["records"]) == 4
    refusals = [
        ([a.out, reference.out], tmp_path / "x1", r"share 1 episodes \(ids \[100000000\]"),
        ([a.out, b.out], Path(a.out), "is one of the runs to merge"),
        ([a.out, b.out], merged, "is not empty"),
    ]
    c = config(export, tmp_path / "h1_other", 1, 1, methods=("RandomExp",))
    evaluate(c, progress=False)
    refusals.append(([a.out, c.out], tmp_path / "x2", r"differ in more than their houses .*settings\.methods"))
    partial = tmp_path / "partial"
    shutil.copytree(b.out, partial)
    lines = (partial / RECORDS_FILE).read_text().splitlines()
    (partial / RECORDS_FILE).write_text("\n".join(line for line in lines if '"method":"Ours-CF"' not in line) + "\n")
    refusals.append(([a.out, str(partial)], tmp_path / "x3", r"1 of 2 episode runs are missing"))
    refusals.append(([a.out, str(tmp_path / "nothing")], tmp_path / "x4", "no records.jsonl"))
    for runs, out, message in refusals:
        before = snapshot(out) if out.exists() else None
        with pytest.raises((MergeError, OSError), match=message):
            merge(runs, out)
        assert (snapshot(out) if out.exists() else None) == before, message
    with pytest.raises(SystemExit) as e:
        cli.main(["merge", a.out, reference.out, "--out", str(tmp_path / "x5")])
    assert e.value.code == 2 and "share 1 episodes" in capsys.readouterr().err and not (tmp_path / "x5").exists()
    assert len(merge([a.out, b.out], merged, overwrite=True)["records"]) == 4
