"""`distnav table`: table II of one suite from runs that scored different rows.

    distnav table data/eval/mp3d_detector data/eval/mp3d_pp data/eval/mp3d_ssc --out data/eval/mp3d_table_ii
    distnav table data/eval/mp3d_detector:RandomExp,FrontierExp data/eval/new_ours --out ...

Each RUN_DIR is the --out of a finished `distnav eval` (its records.jsonl,
navigator/eval/records.py). The runs must hold the same episodes (the same suite, houses and
episode list) under the same suite and navigator settings; they differ in the rows they
scored (methods and semantics) and in the models only those rows use. Every run's rows are
run on their own seeds (navigator/eval/runner.py: a run depends on its episode and row
alone), so rows of separate runs are the rows one run over all of them would have scored,
and the table pairs them by episode as `distnav eval` does.

Refused, each naming the runs and what stops them, before anything is written: a folder that
is no finished run, runs of other episodes or settings, a row scored by two runs, and a
model that two runs' rows use with other weights (the distance export of the Ours-* rows,
Ours-DEF's door classifier, SSCExp's completion, SemExp's policy: compared by content, not
by path). The settings only the rows with a distance source read (the prediction interval,
the distance-from-bins rule, the value smoothing, the kept predictions: records.DISTANCE_SETTINGS) are compared
among the runs that hold such rows: a run of RandomExp and FrontierExp alone gives the same
records at any of them, so it joins those runs whatever it was run with. RUN_DIR:METHODS
takes only the named methods' rows of a run (with each of its semantics), and the run then
counts as one of those rows alone: the baselines of a run whose Ours-CF row was made again
at another prediction interval join the new row.

OUT receives report.md (table II of every row, detector rows first, in the paper's
order of methods; the paired differences the evaluator reports wherever both rows are
there; the runs and their rows), results.json (the joined records, summary and
differences) and config.yaml. Table I and table IV stay in each run's own report.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from datagen.stage_cli import invocation, stage_parser
from navigator.eval.merge import RunRecords, load_run, run_report_job
from navigator.eval.records import DISTANCE_SETTINGS, RECORDS_FILE, comparable, differences, run_reads_distance
from navigator.eval.report import paired_differences, summarize, write_report
from navigator.eval.rundir import OutDirConflict, entries
from navigator.eval.runner import METHODS, SEMANTICS, Runs, jobs, row_label
from navigator.eval.suite_report import comparisons, where_line

# settings that only the rows using them read: they may differ between runs of other rows
ROW_SETTINGS = ("settings.methods", "settings.semantics", "settings.door_export", "settings.ssc_export",
                "settings.semexp_export", "settings.navigator.semexp_every_steps", "rows", "exports")
# read only by the rows with a distance source (records.DISTANCE_SETTINGS): a run of
# baselines joins runs of distance rows at any value; the distance rows' runs must agree
DISTANCE_KEYS = tuple(f"settings.navigator.{k}" for k in DISTANCE_SETTINGS)


class TableError(ValueError):
    """Runs that cannot make one table: names the runs and what stops them."""


def models_of(run: RunRecords) -> dict[str, tuple[str, dict]]:
    """role -> (folder, its recorded digests) of each model the run's rows use."""
    s, exports = run.log.identity["settings"], run.log.identity.get("exports", {})
    methods = set(s["methods"])
    used = {}
    if any(m.startswith("Ours") for m in methods):
        used["the Ours-* rows' distance export"] = s["export"]
    if "Ours-DEF" in methods and s.get("door_export"):
        used["Ours-DEF's door classifier"] = s["door_export"]
    if "SSCExp" in methods:
        used["SSCExp's scene completion"] = s["ssc_export"]
    if "SemExp" in methods:
        used["SemExp's policy"] = s["semexp_export"]
    out = {}
    for role, folder in used.items():
        entry = exports.get(folder, {})
        out[role] = (folder, {k: entry.get(k) for k in ("config_sha256", "weights_sha256")})
    return out


def distance_reader(runs: list[RunRecords]) -> RunRecords | None:
    """The first run with rows that read a distance: the distance settings' reference."""
    return next((r for r in runs if run_reads_distance(r.log.identity)), None)


def check_joinable(runs: list[RunRecords]) -> None:
    """Raise TableError unless the runs share episodes and settings, and no row or model differs."""
    if not runs:
        raise TableError("no run to tabulate")
    first = runs[0]
    ref = comparable(first.log.identity, for_merge=True)
    ref_episodes = [e.to_json() for e in first.episodes]
    # the distance rows' settings are compared among the runs that have such rows
    reader = distance_reader(runs)
    reader_ref = None if reader is None else comparable(reader.log.identity, for_merge=True)
    owner: dict[str, Path] = {}
    models: dict[str, tuple[Path, str, dict]] = {}
    for r in runs:
        if r is not first:
            if [e.to_json() for e in r.episodes] != ref_episodes:
                mine, theirs = {e.episode_id for e in first.episodes}, {e.episode_id for e in r.episodes}
                raise TableError(f"runs {first.folder} and {r.folder} hold other episodes ({len(mine)} and {len(theirs)}; "
                                 f"{len(mine & theirs)} ids in both): one table joins runs of the same suite; "
                                 "for other houses use `distnav merge`, for other worlds `distnav compare`")
            diff = differences(ref, comparable(r.log.identity, for_merge=True), ignore=ROW_SETTINGS + DISTANCE_KEYS)
            if diff:
                raise TableError(f"runs {first.folder} and {r.folder} differ in more than their rows ({first.folder} -> "
                                 f"{r.folder}): " + "; ".join(diff))
        if reader is not None and r is not reader and run_reads_distance(r.log.identity):
            diff = differences(reader_ref, comparable(r.log.identity, for_merge=True), ignore=ROW_SETTINGS)
            if diff:
                raise TableError(f"runs {reader.folder} and {r.folder} differ in more than their rows ({reader.folder} -> "
                                 f"{r.folder}): " + "; ".join(diff))
        for job in jobs(r.cfg):
            if job[0] in owner:
                raise TableError(f"row {job[0]} is in both {owner[job[0]]} and {r.folder}: give each row once")
            owner[job[0]] = r.folder
        for role, (folder, digest) in models_of(r).items():
            if role in models and models[role][2] != digest:
                raise TableError(f"{role} differs between {models[role][0]} ({models[role][1]}) and {r.folder} ({folder}): "
                                 "its weights are not the same, so their rows are not one table's")
            models.setdefault(role, (r.folder, folder, digest))


# the methods in the paper's order of table II: baselines, then ours, then the ceiling
TABLE_ORDER = ("RandomExp", "FrontierExp", "SemExp", "SSCExp", "Ours-PP", "Ours-CF", "Ours-DEF", "Ours-DEF-oracle", "Oracle")


def row_order(labels: set[str]) -> list[str]:
    """The rows present: by semantics (detector, -GT, -GTsensor), then in TABLE_ORDER."""
    order = [row_label(m, sem) for sem in SEMANTICS for m in (*TABLE_ORDER, *(m for m in METHODS if m not in TABLE_ORDER))]
    return [x for x in order if x in labels] + sorted(labels - set(order))


def select_methods(run: RunRecords, methods: list[str], spec: str) -> RunRecords:
    """The run as if it had scored only `methods` (of its --methods, each with all of the
    run's semantics; no ablation rows): its identity, settings and records restricted to them."""
    have = list(run.cfg.methods)
    unknown = [m for m in methods if m not in have]
    if unknown or not methods:
        raise TableError(f"{spec}: the run {run.folder} scored the methods {have}, not {unknown or methods}")
    cfg = replace(run.cfg, methods=tuple(m for m in have if m in methods), ablation=())
    settings = {**run.log.identity.get("settings", {}), "methods": list(cfg.methods), "ablation": []}
    identity = {**run.log.identity, "settings": settings}
    rows = {j[0] for j in jobs(cfg)}
    log = replace(run.log, identity=identity, results=[r for r in run.log.results if r.record["method"] in rows])
    return replace(run, log=log, cfg=cfg)


def load_spec(spec: str | Path) -> RunRecords:
    """A RUN_DIR, or RUN_DIR:METHOD[,METHOD...] for some of its methods' rows."""
    text = str(spec)
    if Path(text).is_dir() or ":" not in text:
        return load_run(text)
    folder, methods = text.rsplit(":", 1)
    return select_methods(load_run(folder), [m for m in methods.split(",") if m], text)


def table(run_dirs: list[str | Path], out: str | Path, overwrite: bool = False) -> dict:
    """Write OUT's report.md and results.json from the runs (see the module docstring)."""
    out = Path(out)
    runs = [load_spec(d) for d in run_dirs]
    check_joinable(runs)
    for r in runs:
        if r.folder.resolve() == out.resolve():
            raise TableError(f"--out {out} is one of the runs; the table goes to a folder of its own")
    run_files, other = entries(out)
    if RECORDS_FILE in run_files:
        raise OutDirConflict(f"--out {out} holds an evaluation run ({out / RECORDS_FILE}); the table goes to a folder of its own")
    if (run_files or other) and not overwrite:
        raise OutDirConflict(f"--out {out} is not empty ({', '.join(run_files + other)}): pass --overwrite to replace its "
                             "report.md, results.json and config.yaml, or choose another folder")
    records = Runs.of([x for run in runs for x in run.log.results]).records
    labels = row_order({x["method"] for x in records})
    summary = summarize(records, labels)
    present = set(labels)
    methods = tuple(m for m in METHODS if any(row_label(m, s) in present for s in SEMANTICS))
    semantics = tuple(s for s in SEMANTICS if any(row_label(m, s) in present for m in METHODS))
    diffs = []
    for ours, against in comparisons(methods, semantics):
        if ours in present:
            diffs += paired_differences(records, ours, [a for a in against if a in present])
    first = runs[0]
    lines = [f"- command: `{invocation('navigator.eval.table')}`",
             f"- {len(first.episodes)} episodes in {where_line(first.cfg, first.episodes)}, the same for every row; "
             f"at most {first.cfg.suite.max_steps} steps",
             "- rows from the runs below (each run's own report has table I and the timing):"]
    reader = distance_reader(runs)
    if reader is not None:
        nav = reader.cfg.navigator
        lines.insert(2, f"- the rows with a distance source: prediction every {nav.predict_every_steps} step(s), "
                        f"distance from bins: {nav.bin_value}, value smoothing {nav.value_smoothing_m} m"
                        + (", each cell's latest prediction kept" if nav.keep_predictions else ""))
    for r in runs:
        used = "; ".join(f"{role}: `{folder}`" for role, (folder, _) in models_of(r).items()) or "no learned model"
        lines.append(f"  - `{r.folder}`: {', '.join(j[0] for j in jobs(r.cfg))} ({used})")
    write_report(out, records, summary, diffs, extra_sections={"Setup": "\n".join(lines)}, title="ObjectNav evaluation: table II",
                 extra_results={"joined_from": [str(r.folder) for r in runs]})
    return {"summary": summary, "diffs": diffs, "records": records}


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = stage_parser(__doc__, prog)
    ap.add_argument("runs", nargs="+", metavar="RUN_DIR", help="the --out folders of finished `distnav eval` runs of one suite; "
                    "RUN_DIR:METHOD[,METHOD...] takes only those methods' rows of a run")
    ap.add_argument("--out", required=True, help="folder of report.md, results.json and config.yaml")
    ap.add_argument("--overwrite", action="store_true", help="replace a non-empty --out's files (never saved in config.yaml)")
    a = ap.parse_args(argv)
    res = run_report_job(ap, a, table)
    print(f"[table] {len(res['summary']['methods'])} rows of {len(a.runs)} runs -> {a.out}/report.md")


if __name__ == "__main__":
    main()
