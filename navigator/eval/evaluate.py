"""`distnav eval`: every method on the same ObjectNav episodes in held-out houses, one report.

    distnav eval --config navigator/configs/mp3d.yaml          # = python -m navigator.eval.evaluate ... (the default suite)
    distnav eval --export data/exports/mp3d --out data/eval/default
        [--world small] [--houses 12] [--episodes-per-house 3] [--workers 2] [--methods Ours-CF FrontierExp]
        [--semantics detector gt] [--ablation data/ablate/*/export] [--figures 2]
        [--figure-episodes 110000101 --figure-methods Ours-CF Oracle]   # figures of chosen episodes
        [--backend ray --address auto]                      # one task per house on a Ray cluster
        [--overwrite]                                       # replace another run's files in --out
    distnav merge data/eval/h0_19 data/eval/h20_79 --out data/eval/h0_79   # disjoint runs, one report

What runs is in navigator/eval/runner.py (methods, success, SPL), the episodes in
navigator/eval/episodes.py (episode ids: house_seed * 100 + the episode's index in its
house, unique across suites). Houses are spread over spawned processes (one torch thread
each, navigator/eval/backends.py).

Outputs under --out: episodes.json (the fixed episode list); records.jsonl (the run's
identity on its first line, then one line per finished episode run, appended and fsync'd as
it comes back: navigator/eval/records.py); results.json (every record, the summary, the
paired differences, timing); report.md (table II with bootstrap 95% intervals and episode
counts, Ours-CF against the baselines with paired-bootstrap intervals, table I measured
during navigation, table III for --ablation exports, table IV timing and episodes per hour);
figures/ (an MP4 and a PNG strip per figure episode); config.yaml (the settings resolved
from --config and the flags: `--config` it to rerun or resume).

Resume: a killed run is continued by the same command (or `--config <out>/config.yaml`):
the runs in records.jsonl are skipped, a torn last line is dropped with a message, and the
final results.json and report.md are those of an uninterrupted run (but for timing). Into an
--out that holds a run of other settings (or files of no run to resume), the evaluator
refuses to start and names what differs; `--overwrite` removes that run's files (the six
above, nothing else) first. Every argument is checked (exports loaded, episodes drawn,
figure episodes found) before anything in --out is written; a second evaluator into the
same --out fails at once (navigator/eval/rundir.py). `distnav merge` (navigator/eval/merge.py)
joins the records of disjoint runs (other houses, the same settings) into one report.
"""

from __future__ import annotations

import sys
import time
from collections import defaultdict
from dataclasses import dataclass, replace
from pathlib import Path

from tqdm import tqdm

from datagen.stage_cli import invocation, save_config, stage_parser
from datagen.world.worlds import WORLDS
from navigator.agent.config import NavigatorConfig
from navigator.agent.stall import STALL_FALLBACKS
from navigator.eval.backends import BACKENDS, HouseTask, run_houses
from navigator.eval.episodes import MAX_EPISODES_PER_HOUSE, EpisodeSpec, SuiteConfig, load_episodes, make_episodes, save_episodes
from navigator.eval.records import (
    RECORDS_FILE,
    RecordsFileError,
    RecordsLog,
    RecordsWriter,
    comparable,
    differences,
    expected_keys,
    export_entry,
    read_records,
    run_identity,
)
from navigator.eval.rundir import OutDirConflict, OutDirLock, OutDirLocked, clear_run, entries
from navigator.eval.runner import DEFAULT_METHODS, METHODS, SEMANTICS, EpisodeResult, EvalConfig, Runs
from navigator.eval.suite_report import comparisons, figure_ids, figure_paths, suite_report, timing_ms

__all__ = ["Plan", "comparisons", "evaluate", "main", "parser", "prepare", "run", "timing_ms"]


def _check_exports(cfg: EvalConfig) -> dict[str, dict]:
    """Load every export once here, so a bad one fails before anything is written; folder
    -> its records entry (digests, partition, provenance)."""
    from model.export import load_export

    folders = ([cfg.export] if any(m.startswith("Ours") for m in cfg.methods) else []) + list(cfg.ablation)
    out = {}
    for f in folders:
        _, ec = load_export(f)
        out[f] = export_entry(f, ec.partition_m, ec.provenance)
    from model.completion import load_completion_export
    from model.door_net import load_door_export
    from model.semexp_net import load_semexp_export

    # the SSCExp rows' scene completion, the Ours-DEF rows' door classifier and the SemExp
    # rows' policy, by their digests
    for folder, kind, load in ((cfg.ssc_export if "SSCExp" in cfg.methods else "", "scene completion", load_completion_export),
                               (cfg.door_export, "door classifier", load_door_export),
                               (cfg.semexp_export if "SemExp" in cfg.methods else "", "SemExp policy", load_semexp_export)):
        if folder:
            _, doc = load(folder)
            out[folder] = {"kind": kind, "weights_sha256": doc["weights_sha256"], "provenance": doc.get("provenance", {})}
    return out


def _ids(episodes: list[EpisodeSpec], most: int = 6) -> str:
    ids = [e.episode_id for e in episodes]
    return ", ".join(map(str, ids[:most])) + (f", ... ({len(ids)} in all)" if len(ids) > most else "")


def check(cfg: EvalConfig, backend: str = "local") -> tuple[list[EpisodeSpec], tuple[int, ...], dict[str, dict]]:
    """Everything that can be checked before a run writes: the backend, the exports (each
    loaded), the episode list (drawn) and the figure episodes (found in it). Writes nothing;
    returns (episodes, figure episode ids, exports' entries)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
    exports = _check_exports(cfg)
    episodes = make_episodes(cfg.suite)
    if not episodes:
        raise ValueError(f"suite {cfg.suite} has no episode (no house with a reachable goal category)")
    fig = figure_ids(cfg, episodes)
    unknown = sorted(set(fig) - {e.episode_id for e in episodes})
    if unknown:
        raise ValueError(f"figure episodes {unknown} are not in the suite, whose episode ids (house_seed * "
                         f"{MAX_EPISODES_PER_HOUSE} + index in the house) are {_ids(episodes)}")
    return episodes, fig, exports


@dataclass
class Plan:
    """A checked run whose identity is written and whose folder is locked: what `run`
    carries out. `done`: the results already in records.jsonl (a resumed run)."""

    cfg: EvalConfig
    episodes: list[EpisodeSpec]
    figure_ids: tuple[int, ...]
    exports: dict[str, dict]
    done: list[EpisodeResult]
    sessions: list[dict]
    writer: RecordsWriter
    lock: OutDirLock

    def close(self) -> None:
        self.writer.close()
        self.lock.release()


def _previous(out: Path, identity: dict, cfg: EvalConfig, episodes: list[EpisodeSpec], overwrite: bool) -> RecordsLog | None:
    """The records of the run in `out` to resume, None for a fresh start; OutDirConflict
    where `out` holds anything else (unless `overwrite`, which clears it)."""
    run_files, other = entries(out)
    if overwrite:
        clear_run(out)
        return None
    records = out / RECORDS_FILE
    if records.exists():
        try:
            log = read_records(records, quiet=True)  # the torn tail is told of once this run resumes
        except RecordsFileError as e:
            raise RecordsFileError(f"{e} (pass --overwrite to start the run in {out} afresh)") from e
        diff = differences(comparable(log.identity), comparable(identity))
        if diff:
            raise OutDirConflict(
                f"--out {out} holds a run of other settings ({records}, old -> new): " + "; ".join(diff)
                + ". Rerun with its settings to resume it (--config " + str(out / "config.yaml")
                + "), pass --overwrite to replace it, or choose another --out")
        extra = log.keys - expected_keys(cfg, episodes)
        if extra:
            raise OutDirConflict(f"{records}: runs that are not in this suite, e.g. {sorted(extra)[:3]}")
        return log
    leftover = [n for n in run_files if n != "episodes.json"] + other
    same = True
    if "episodes.json" in run_files:
        try:
            same = load_episodes(out / "episodes.json") == (cfg.suite, episodes)
        except ValueError:
            same = False
        leftover += [] if same else ["episodes.json (another episode list)"]
    if leftover:
        raise OutDirConflict(
            f"--out {out} is not empty ({', '.join(leftover)}) and holds no {RECORDS_FILE} of a run to resume: the files of "
            "another run (or of an evaluator older than the records file). Pass --overwrite to replace the run's files, "
            "or choose another --out")
    return None


def prepare(cfg: EvalConfig, backend: str = "local", overwrite: bool = False) -> Plan:
    """Check everything (`check`), then lock --out, decide between a fresh start and a
    resume (or refuse, see _previous), write the run's identity (episodes.json, the first
    line of records.jsonl) and open the records file for appending."""
    episodes, fig, exports = check(cfg, backend)
    identity = run_identity(cfg, exports, episodes)
    out = Path(cfg.out)
    entries(out)  # a file where the folder should be fails before the folder is made
    lock = OutDirLock(out)
    try:
        log = _previous(out, identity, cfg, episodes, overwrite)
        try:
            stale = log is None or load_episodes(out / "episodes.json") != (cfg.suite, episodes)
        except ValueError:
            stale = True
        if stale:
            save_episodes(out / "episodes.json", cfg.suite, episodes)
        writer = RecordsWriter(out / RECORDS_FILE, identity=identity if log is None else None, log=log)
    except BaseException:
        lock.release()
        raise
    if log is not None:
        if log.torn_bytes:
            print(f"[eval] {log.path}: dropped a torn last line ({log.torn_bytes} bytes, written when the run was killed); "
                  "the episode run it held, if any, is done again", file=sys.stderr)
        total = len(expected_keys(cfg, episodes))
        print(f"[eval] resuming {out}: {len(log.results)} of {total} episode runs are in {RECORDS_FILE}, "
              f"{total - len(log.results)} to run", file=sys.stderr)
    return Plan(cfg, episodes, fig, exports, [] if log is None else log.results, [] if log is None else log.sessions,
                writer, lock)


def _command() -> str:
    cmd = invocation("navigator.eval.evaluate")  # a command line, or the function called from Python
    return cmd if cmd.startswith("distnav") or "evaluate" in sys.argv[0] else "navigator.eval.evaluate.evaluate()"


def run(plan: Plan, progress: bool = True, backend: str = "local", address: str | None = None) -> dict:
    """Run what the records file lacks (each result appended as it comes back), then write
    results.json and report.md from all of them."""
    cfg = plan.cfg
    done = {r.key for r in plan.done}
    by_house: dict[int, list[EpisodeSpec]] = defaultdict(list)
    for e in plan.episodes:
        by_house[e.house_seed].append(e)
    expected = expected_keys(cfg, plan.episodes)
    tasks: list[HouseTask] = []
    for seed, eps in by_house.items():
        mine = expected_keys(cfg, eps)
        if mine - done:
            tasks.append((seed, eps, frozenset(mine & done)))
    new: list[EpisodeResult] = []
    bar = tqdm(total=len(expected - done), desc="episode runs", unit="run", disable=not progress)

    def on_result(r: EpisodeResult) -> None:
        plan.writer.append(r)
        new.append(r)
        bar.update(1)

    t0 = time.perf_counter()
    try:
        run_houses(cfg, tasks, plan.figure_ids, on_result, backend, address)
    finally:
        bar.close()
    wall_s = time.perf_counter() - t0
    sessions = list(plan.sessions)
    if new:
        sessions.append(plan.writer.session(len(new), wall_s, cfg.workers, backend))
    results = plan.done + new
    missing = expected - {r.key for r in results}
    if missing:
        raise RuntimeError(f"{len(missing)} episode runs came back from no worker, e.g. {sorted(missing)[:3]}")
    return suite_report(cfg, Runs.of(results), plan.episodes, plan.exports, command=_command(), sessions=sessions,
                        figures=figure_paths(cfg, plan.episodes, Path(cfg.out), "figures"), wall_s=wall_s)


def evaluate(cfg: EvalConfig, progress: bool = True, backend: str = "local", address: str | None = None,
             overwrite: bool = False) -> dict:
    """Run the suite into cfg.out, resuming what its records file holds: houses over
    `cfg.workers` local processes, or over a Ray cluster (backend "ray", `address` "auto"
    or host:port; one task per house). `overwrite`: replace another run's files there."""
    plan = prepare(cfg, backend, overwrite)
    try:
        return run(plan, progress, backend, address)
    finally:
        plan.close()


def parser(prog: str | None = None):
    """The command line of `distnav eval`: the suite (which episodes), the methods, the
    navigator's settings, how to run; `--config` reads a YAML of them (navigator/configs/)."""
    ap = stage_parser(__doc__, prog)
    ap.add_argument("--export", default=EvalConfig.export, help="the export folder of the Ours-* rows (config.json + model.safetensors)")
    ap.add_argument("--out", default=EvalConfig.out,
                    help="folder of episodes.json, records.jsonl, results.json, report.md, figures/, config.yaml; a run there "
                         "of the same settings is resumed, one of others refused (see --overwrite)")
    ap.add_argument("--world", default=SuiteConfig.world,
                    help=f"the named world of the houses (datagen/world/worlds.py), one of {list(WORLDS)}")
    ap.add_argument("--split", default=SuiteConfig.split, choices=["test", "val"], help="held-out house split")
    ap.add_argument("--first-house", type=int, default=SuiteConfig.first_house, help="first house index of the split")
    ap.add_argument("--houses", type=int | None, default=None, help="houses, from --first-house on (default 20; with --scenes-dir every floor)")
    ap.add_argument("--scenes-dir", default=SuiteConfig.scenes_dir,
                    help="a directory of scans (Matterport3D, ScanNet, HM3D, Replica, labelled meshes; datagen/world/scan_dir.py): "
                         "its floors are the houses instead of the world's (--world, --split unused)")
    ap.add_argument("--episodes-per-house", type=int, default=SuiteConfig.episodes_per_house, help="episodes per house (goal, start pose)")
    ap.add_argument("--max-steps", type=int, default=SuiteConfig.max_steps, help="the step budget of an episode (actions)")
    ap.add_argument("--min-start-margin-m", type=float, default=SuiteConfig.min_start_margin_m,
                    help="an episode starts at least this far (geodesic, m) outside its goal's success region, so its l is at "
                         "least this: 1 (Habitat's rule) in the suites; e.g. 15 for a suite of long episodes only")
    ap.add_argument("--seed", type=int, default=SuiteConfig.seed, help="seed of the episode draw (goals, start poses)")
    ap.add_argument("--workers", type=int, default=EvalConfig.workers, help="worker processes (one torch thread each); results do not depend on it")
    ap.add_argument("--backend", default="local", choices=["local", "ray"], help="local processes or a Ray cluster (one task per house)")
    ap.add_argument("--address", type=str | None, default=None, help="Ray cluster address (with --backend ray), e.g. auto")
    ap.add_argument("--methods", nargs="+", default=list(DEFAULT_METHODS), choices=list(METHODS), metavar="METHOD",
                    help=f"rows of table II, some of {list(METHODS)}")
    ap.add_argument("--semantics", nargs="+", default=list(EvalConfig.semantics), choices=list(SEMANTICS), metavar="SEMANTICS",
                    help=f"semantics of the rows, some of {list(SEMANTICS)}: detector frames; gt_map: the paper's -GT rows (the "
                         "ground-truth semantic map in the explored area); gt: the -GTsensor rows (ground-truth frames through the mapper)")
    ap.add_argument("--ablation", nargs="*", default=[], help="export folders: Ours-CF (detector) with each, table III")
    ap.add_argument("--ssc-export", default="", help="a `distnav train-ssc` export: the SSCExp rows' scene completion")
    ap.add_argument("--semexp-export", default="", help="a `distnav train-semexp` export: the SemExp rows' global policy")
    ap.add_argument("--door-export", default="", help="a `distnav train-doors` export: Ours-DEF's door classifier (default: the "
                                                      "world's door masks); add Ours-DEF-oracle to --methods to compare")
    nav, stall = NavigatorConfig(), NavigatorConfig().stall
    ap.add_argument("--bin-value", default=nav.bin_value, choices=["expected", "midpoint"],
                    help="how a bin prediction becomes metres: its expected value or the bin's midpoint")
    ap.add_argument("--value-smoothing-m", type=float, default=nav.value_smoothing_m,
                    help="Gaussian sigma (m) applied to the predicted distance before the strategies' argmin; 0: none")
    ap.add_argument("--predict-every", type=int, default=nav.predict_every_steps, help="steps between two predictions of the network")
    ap.add_argument("--far-min-prob", type=float | None, default=nav.far_min_prob,
                    help="a cell is far (the last bin) when that bin's probability is at least this; default: when it is the most likely bin")
    ap.add_argument("--goal-tie-m", type=float, default=nav.goal_tie_m,
                    help="CF / DEF: predicted distances within this of the best are a tie, broken by the planner's distance")
    ap.add_argument("--goal-done-radius-m", type=float, default=nav.goal_done_radius_m,
                    help="a reached or failed mid-term goal rules out the candidates within this radius (m)")
    ap.add_argument("--far-value-m", type=float | None, default=nav.far_value_m,
                    help="a cell is far also when its predicted distance (m, after the smoothing) is at least this; default: the bin rule alone")
    ap.add_argument("--fallback-hold-steps", type=int, default=nav.fallback_hold_steps,
                    help="once every candidate reads far, keep to the random fallback this many steps before a prediction may "
                         "set a goal again; 0: no hold")
    ap.add_argument("--keep-predictions", action="store_true",
                    help="keep each cell's latest prediction after the local window has moved off it (the frontier behind "
                         "the agent stays a candidate); default: only the last prediction's window has values")
    ap.add_argument("--stall-window-steps", type=int, default=stall.window_steps,
                    help="the stall fallback (--stall-fallback) for --stall-fallback-steps when the explored area grew "
                         f"< {stall.min_gain_m2:g} m^2 over this many strategy steps (navigator/agent/stall.py); 0: never")
    ap.add_argument("--stall-fallback-steps", type=int, default=stall.fallback_steps, help="steps the stall fallback drives")
    ap.add_argument("--stall-fallback", default=stall.fallback, choices=list(STALL_FALLBACKS),
                    help="the baseline that drives after a stall: FrontierExp (frontier) or RandomExp from its next corner (random)")
    ap.add_argument("--figures", type=int, default=EvalConfig.figures, help="episodes (first of the first houses) with an MP4 and a PNG strip")
    ap.add_argument("--figure-episodes", type=int, nargs="*", default=[],
                    help="these episode ids instead (episodes.json; house_seed * 100 + index in the house)")
    ap.add_argument("--figure-methods", nargs="+", default=list(EvalConfig.figure_methods), metavar="ROW",
                    help="row labels that get figures, e.g. Ours-CF Oracle-GT")
    ap.add_argument("--strict", action="store_true", help="with --scenes-dir: any import or floor warning of a scan is an error, before anything is written")
    ap.add_argument("--overwrite", action="store_true",
                    help="remove the files of another run in --out (episodes.json, records.jsonl, results.json, report.md, "
                         "figures/, config.yaml; nothing else) instead of refusing; never saved in config.yaml")
    return ap


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = parser(prog)
    a = ap.parse_args(argv)
    try:
        suite = SuiteConfig(world=a.world, split=a.split, first_house=a.first_house, num_houses=a.houses, episodes_per_house=a.episodes_per_house,
                            max_steps=a.max_steps, seed=a.seed, scenes_dir=a.scenes_dir,
                            min_start_margin_m=a.min_start_margin_m)
        nav = NavigatorConfig()
        nav = replace(nav, bin_value=a.bin_value, predict_every_steps=a.predict_every, value_smoothing_m=a.value_smoothing_m,
                      far_min_prob=a.far_min_prob, far_value_m=a.far_value_m, goal_tie_m=a.goal_tie_m, goal_done_radius_m=a.goal_done_radius_m, fallback_hold_steps=a.fallback_hold_steps,
                      keep_predictions=a.keep_predictions,
                      stall=replace(nav.stall, window_steps=a.stall_window_steps, fallback_steps=a.stall_fallback_steps,
                                    fallback=a.stall_fallback))
        for f in [a.export, *a.ablation]:
            if not (Path(f) / "config.json").is_file() and (any(m.startswith("Ours") for m in a.methods) or f != a.export):
                raise ValueError(f"export {f}: no config.json there (train one with `distnav train`, or pass --export)")
        cfg = EvalConfig(export=a.export, out=a.out, suite=suite, methods=tuple(a.methods), semantics=tuple(a.semantics),
                         ablation=tuple(a.ablation), workers=a.workers, figures=a.figures, navigator=nav,
                         figure_episodes=tuple(a.figure_episodes), figure_methods=tuple(a.figure_methods), door_export=a.door_export,
                         ssc_export=a.ssc_export, semexp_export=a.semexp_export)
    except ValueError as e:
        ap.error(str(e))
    try:
        if a.strict and cfg.suite.scenes_dir:  # every scan floor checked before anything is written
            from datagen.world.scan_dir import check_scans_strictly

            check_scans_strictly(cfg.suite.scenes_dir, cfg.suite.min_band_overlap_m)
        plan = prepare(cfg, a.backend, a.overwrite)
    except (ValueError, OSError, OutDirLocked) as e:  # a bad export, a refused or locked --out, ...
        ap.error(str(e))
    try:
        saved = a.clone()
        saved.overwrite = False  # a rerun with this file resumes, never wipes
        save_config(ap, saved, Path(a.out) / "config.yaml")
        res = run(plan, backend=a.backend, address=a.address)
    finally:
        plan.close()
    print((Path(a.out) / "report.md").read_text())
    print(f"[eval] {len(res['records'])} runs ({res['wall_s'] / 60:.1f} min in this session) -> {a.out}/report.md")


if __name__ == "__main__":
    main()
