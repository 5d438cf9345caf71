"""`distnav merge`: the records of disjoint evaluation runs joined into one report.

    distnav merge data/eval/h0_19 data/eval/h20_79 --out data/eval/h0_79 [--overwrite]
    python -m navigator.eval.merge RUN_DIR [RUN_DIR ...] --out MERGED

Each RUN_DIR is the --out of a finished `distnav eval` (its records.jsonl,
navigator/eval/records.py). The runs must differ in their houses alone: the same methods,
semantics, navigator settings, suite settings but the house range (split, seed, episodes
per house, step budget, ...) and the same exports (compared by content, not path; the
figures settings may differ). Their episodes must be disjoint. Since a house's episodes do
not depend on the other houses of its suite (navigator/eval/episodes.py), runs over house
ranges [a, b) and [b, c) merge into the records, summary, paired differences and tables
of one run over [a, c) (table IV's timing and the episodes per hour come from the runs'
own measurements).

MERGED receives records.jsonl (the joined records, so that merged runs merge again),
results.json and report.md (as `distnav eval` writes them: table II with intervals, the
paired differences, tables I, III and IV from the saved confusion and timing sums; the
figures listed in the runs' own folders) and config.yaml. An --out that is one of the runs,
or a non-empty one without --overwrite, is refused; so are incomplete runs (resume them
first), overlapping episodes and runs of other settings, each with the runs and the setting
named, before anything is written.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from datagen.stage_cli import invocation, save_config, stage_parser
from navigator.eval.episodes import MAX_EPISODES_PER_HOUSE, EpisodeSpec
from navigator.eval.records import (
    RECORDS_FILE,
    RecordsLog,
    comparable,
    differences,
    episodes_of,
    eval_config,
    expected_keys,
    normalized,
    read_records,
    write_records,
)
from navigator.eval.rundir import OutDirConflict, OutDirLock, OutDirLocked, clear_run, entries
from navigator.eval.runner import EvalConfig, Runs
from navigator.eval.suite_report import figure_paths, suite_report


class MergeError(ValueError):
    """Runs that cannot be merged: names the runs and what stops them."""


@dataclass(frozen=True)
class RunRecords:
    """One finished run to merge: its folder, its records file, its settings and episodes."""

    folder: Path
    log: RecordsLog
    cfg: EvalConfig
    episodes: list[EpisodeSpec]


def load_run(folder: str | Path) -> RunRecords:
    """The records of a finished run; an error naming the folder if it has none or lacks runs."""
    folder = Path(folder)
    path = folder / RECORDS_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{folder}: no {RECORDS_FILE}, not the --out of a `distnav eval` run (an evaluator older "
                                "than the records file wrote ids that restart at each suite: rerun it)")
    log = read_records(path, quiet=True)  # a torn tail is a run missing below, or a session line
    cfg = eval_config(log.identity, str(folder), f"{path}, line 1")
    episodes = episodes_of(log.identity, str(path))
    want = expected_keys(cfg, episodes)
    missing = sorted(want - log.keys)
    if missing:
        raise MergeError(f"{folder}: {len(missing)} of {len(want)} episode runs are missing from {path}, e.g. {missing[:3]} "
                         f"(an interrupted run: resume it with `distnav eval --config {folder / 'config.yaml'}`)")
    return RunRecords(folder, log, cfg, episodes)


def check_mergeable(runs: list[RunRecords]) -> None:
    """Raise MergeError unless the runs share their settings (but the houses) and no episode."""
    if not runs:
        raise MergeError("no run to merge")
    first = runs[0]
    ref = comparable(first.log.identity, for_merge=True)
    for other in runs[1:]:
        diff = differences(ref, comparable(other.log.identity, for_merge=True))
        if diff:
            raise MergeError(f"runs {first.folder} and {other.folder} differ in more than their houses ({first.folder} -> "
                             f"{other.folder}): " + "; ".join(diff) + ". Only runs of the same settings merge")
    owner: dict[int, Path] = {}
    for r in runs:
        shared = [e.episode_id for e in r.episodes if e.episode_id in owner]
        if shared:
            houses = sorted({i // MAX_EPISODES_PER_HOUSE for i in shared})
            raise MergeError(f"runs {owner[shared[0]]} and {r.folder} share {len(shared)} episodes (ids {shared[:6]}, house seeds "
                             f"{houses[:6]}): merge joins disjoint runs, over other houses")
        owner.update({e.episode_id: r.folder for e in r.episodes})


def merge(run_dirs: list[str | Path], out: str | Path, overwrite: bool = False) -> dict:
    """Merge the runs in `run_dirs` into `out` (see the module docstring); returns what
    suite_report returns."""
    out = Path(out)
    runs = [load_run(d) for d in run_dirs]
    for r in runs:
        if r.folder.resolve() == out.resolve():
            raise MergeError(f"--out {out} is one of the runs to merge; the merged report goes to a new folder")
    check_mergeable(runs)
    run_files, other = entries(out)
    if (run_files or other) and not overwrite:
        raise OutDirConflict(f"--out {out} is not empty ({', '.join(run_files + other)}): pass --overwrite to replace the run "
                             "files there, or choose another folder")
    first = runs[0]
    episodes = sorted((e for r in runs for e in r.episodes), key=lambda e: e.episode_id)
    results = [x for r in runs for x in r.log.results]
    sessions = [s for r in runs for s in r.log.sessions]
    merged_from = [str(r.folder) for r in runs]
    identity = normalized({
        **first.log.identity, "house_ranges": [h for r in runs for h in r.log.identity.get("house_ranges", [])],
        "episodes": [e.to_json() for e in episodes], "merged_from": merged_from,
    })
    cfg = replace(first.cfg, out=str(out))
    with OutDirLock(out, "merge"):
        if overwrite:
            clear_run(out)
        write_records(out / RECORDS_FILE, identity, results, sessions)
        figures = [p for r in runs for p in figure_paths(r.cfg, r.episodes, r.folder, str(r.folder / "figures"))]
        return suite_report(cfg, Runs.of(results), episodes, first.log.identity.get("exports", {}),
                            command=invocation("navigator.eval.merge"), sessions=sessions, figures=figures,
                            wall_s=sum(float(s.get("wall_s", 0.0)) for s in sessions), extra_results={"merged_from": merged_from})


def parser(prog: str | None = None):
    ap = stage_parser(__doc__, prog)
    ap.add_argument("runs", nargs="+", metavar="RUN_DIR", help="the --out folders of finished `distnav eval` runs over disjoint houses")
    ap.add_argument("--out", required=True, help="folder of the merged records.jsonl, results.json, report.md, config.yaml")
    ap.add_argument("--overwrite", action="store_true", help="replace the run files in a non-empty --out (never saved in config.yaml)")
    return ap


def run_report_job(ap, a, job) -> dict:
    """A report job's command line (merge, table): `job(runs, out, overwrite)`, its refusals as
    usage errors (nothing is written before them), then config.yaml (without --overwrite)
    beside the report, and the report on stdout; returns what the job returns."""
    try:
        res = job(list(a.runs), a.out, a.overwrite)
    except (ValueError, OSError, OutDirLocked) as e:  # nothing written before these
        ap.error(str(e))
    saved = a.clone()
    saved.overwrite = False
    save_config(ap, saved, Path(a.out) / "config.yaml")
    print((Path(a.out) / "report.md").read_text())
    return res


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = parser(prog)
    a = ap.parse_args(argv)
    res = run_report_job(ap, a, merge)
    print(f"[merge] {len(res['records'])} runs of {len(a.runs)} folders -> {a.out}/report.md")


if __name__ == "__main__":
    main()
