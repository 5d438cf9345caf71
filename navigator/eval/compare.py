"""`distnav compare`: finished evaluation runs side by side, one table (issue 20's
generalisation table: one export on several worlds, several exports on one world).

    distnav compare data/eval/mp3d data/eval/gen_small data/eval/gen_unzoned --out data/eval/generalisation
        [--rows Ours-CF RandomExp FrontierExp Oracle] [--against RandomExp FrontierExp]

Each run is the `--out` folder of a finished `distnav eval` (its results.json). A row of
the table is a run: its world, split, houses, episodes and export, then for each method
row asked for the average success and SPL with their 95 % bootstrap intervals, and the
paired differences Ours-CF - baseline for each `--against` row that the run's report
computed. A method the run did not score shows "—". The table goes to stdout and to
`<out>/compare.md`, the numbers to `<out>/results.json`.
"""

from __future__ import annotations

import json
from pathlib import Path

from datagen.stage_cli import save_results, stage_parser
from datagen.world.worlds import PRE_WORLD_RECORDS

DEFAULT_ROWS = ("Ours-CF", "RandomExp", "FrontierExp", "Oracle")
DEFAULT_AGAINST = ("RandomExp", "FrontierExp")


def load_results(folder: str | Path) -> dict:
    """A finished run's results.json, with an error naming the folder when it has none."""
    path = Path(folder) / "results.json"
    if not path.is_file():
        raise FileNotFoundError(f"{folder}: no results.json: not the --out of a finished `distnav eval` run "
                                "(an interrupted one writes it when resumed to the end)")
    try:
        res = json.loads(path.read_text())
    except ValueError as e:
        raise ValueError(f"{path}: not JSON ({e})") from e
    ok = isinstance(res, dict) and isinstance(res.get("summary"), dict) and isinstance(res["summary"].get("cells"), dict)
    if not ok or not isinstance(res.get("eval_config"), dict) or not isinstance(res["eval_config"].get("suite"), dict):
        raise ValueError(f"{path}: not the results of a `distnav eval` run (no summary.cells or eval_config.suite)")
    return res


def run_row(folder: str | Path, res: dict, rows: tuple[str, ...], against: tuple[str, ...]) -> dict:
    """One run's line of the table: its suite, export, and per method row its average
    success and SPL with intervals (None where the run did not score it), and the paired
    differences of Ours-CF against `against`."""
    cfg, cells = res["eval_config"], res["summary"]["cells"]
    if "gt" in cfg.get("semantics", ()) and "gt_map" not in cfg.get("semantics", ()):
        # semantics "gt" are the -GTsensor rows; runs before issue 22 labelled them "-GT"
        cells = {(f"{k}sensor" if k.endswith("-GT") else k): v for k, v in cells.items()}
    suite = cfg["suite"]
    out = {
        "run": str(folder), "world": suite.get("world", PRE_WORLD_RECORDS), "split": suite["split"],
        "houses": f"{suite['first_house']}-{suite['first_house'] + suite['num_houses'] - 1}",
        "episodes": max((c["average"]["n"] for c in cells.values()), default=0), "export": cfg.get("export"),
        "rows": {}, "diffs": {},
    }
    for row in rows:
        c = cells.get(row, {}).get("average")
        out["rows"][row] = None if c is None else {k: c[k] for k in ("n", "success", "success_lo", "success_hi", "spl", "spl_lo", "spl_hi")}
    for d in res.get("diffs", []):
        if d.get("ours") == "Ours-CF" and d.get("against") in against:
            out["diffs"][d["against"]] = {k: d[k] for k in ("n", "success_diff", "success_lo", "success_hi", "spl_diff", "spl_lo", "spl_hi")}
    return out


def _interval(mean: float, lo: float, hi: float, signed: bool = False) -> str:
    f = "{:+.2f}" if signed else "{:.2f}"
    return f"{f.format(mean)} [{f.format(lo)}, {f.format(hi)}]"


def table(lines: list[dict], rows: tuple[str, ...], against: tuple[str, ...]) -> str:
    """The Markdown table of `run_row` lines."""
    head = ["run", "world", "split", "houses", "episodes", "export"]
    for r in rows:
        head += [f"{r} success", f"{r} SPL"]
    for a in against:
        head += [f"Δ success Ours-CF − {a}", f"Δ SPL Ours-CF − {a}"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for ln in lines:
        cells = [Path(ln["run"]).name, ln["world"], ln["split"], ln["houses"], str(ln["episodes"]), str(ln["export"])]
        for r in rows:
            c = ln["rows"][r]
            cells += ["—", "—"] if c is None else [_interval(c["success"], c["success_lo"], c["success_hi"]),
                                                   _interval(c["spl"], c["spl_lo"], c["spl_hi"])]
        for a in against:
            d = ln["diffs"].get(a)
            cells += ["—", "—"] if d is None else [_interval(d["success_diff"], d["success_lo"], d["success_hi"], True),
                                                   _interval(d["spl_diff"], d["spl_lo"], d["spl_hi"], True)]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def compare(runs: list[str], rows: tuple[str, ...] = DEFAULT_ROWS, against: tuple[str, ...] = DEFAULT_AGAINST) -> tuple[list[dict], str]:
    """Every run's line and the table (all runs are read before anything is written)."""
    if not runs:
        raise ValueError("no run to compare")
    lines = [run_row(f, load_results(f), rows, against) for f in runs]
    return lines, table(lines, rows, against)


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = stage_parser(__doc__, prog)
    ap.add_argument("runs", nargs="+", help="the --out folders of finished `distnav eval` runs")
    ap.add_argument("--rows", nargs="+", default=list(DEFAULT_ROWS), metavar="ROW", help="method rows of table II to show (e.g. Ours-CF-GT)")
    ap.add_argument("--against", nargs="*", default=list(DEFAULT_AGAINST), metavar="ROW",
                    help="baselines of the paired differences Ours-CF - baseline (as the runs' reports computed them)")
    ap.add_argument("--out", type=str, default="data/eval/compare", help="folder of compare.md, results.json and config.yaml")
    a = ap.parse_args(argv)
    try:
        lines, md = compare(list(a.runs), tuple(a.rows), tuple(a.against))
    except (ValueError, OSError) as e:
        ap.error(str(e))
    save_results(ap, a, a.out, {"runs": lines})
    (Path(a.out) / "compare.md").write_text(md)
    print(md)
    print(f"[compare] {len(lines)} runs -> {a.out}/compare.md")


if __name__ == "__main__":
    main()
