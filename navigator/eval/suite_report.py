"""The report of a suite's episode runs: results.json and report.md under a run's folder.

`suite_report(cfg, runs, episodes, exports, ...)` is what `distnav eval` writes at the end
of a run (navigator/eval/evaluate.py) and `distnav merge` for joined runs
(navigator/eval/merge.py), from the same inputs: the EvalConfig, the summed Runs (records,
table I counts, table IV sums, navigator/eval/runner.py), the episode list, the exports'
entries (navigator/eval/records.py: partition, provenance) and the sessions that ran them.
Table II with bootstrap intervals, the paired differences, table I measured during
navigation, table III for --ablation exports, table IV and the episodes per hour; the
statistics and tables themselves are navigator/eval/report.py's.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path

from datagen.spec import SPEC
from datagen.world.scan_dir import scan_floors
from navigator.agent.record import TIMING_STAGES
from navigator.eval.episodes import EpisodeSpec
from navigator.eval.records import partition_of
from navigator.eval.report import (
    paired_differences,
    summarize,
    table_i_markdown,
    table_iii_markdown,
    timing_markdown,
    write_report,
)
from navigator.eval.runner import METHODS, EvalConfig, Runs, figure_name, jobs, row_label


def timing_ms(sums_ms: dict[str, float], label: str) -> dict[str, float]:
    """Per-step milliseconds of one method, in table IV's rows, from Runs.timing_ms."""
    steps = sums_ms.get(f"{label}:steps", 0)
    if not steps:
        return {}
    ms = lambda k: sums_ms.get(f"{label}:{k}", 0.0) / steps  # noqa: E731
    out = {k: ms(k) for k in TIMING_STAGES}
    out["total"] = total = sum(out.values())
    out["simulator + evaluator"] = ms("wall") - total
    return out


def comparisons(methods: tuple[str, ...], semantics: tuple[str, ...]) -> list[tuple[str, list[str]]]:
    """The report's paired differences, (row, rows it is compared with), per semantics:
    Ours-CF against FrontierExp and RandomExp (point 3 of the method's claim), Ours-PP,
    Ours-DEF and the Oracle (the headroom of a perfect prediction) against RandomExp, and
    Ours-CF against the Oracle; each where the suite ran both sides."""
    ran, out = set(methods), []
    for sem in semantics:
        baselines = [row_label(m, sem) for m in ("FrontierExp", "RandomExp") if m in ran]
        if "Ours-CF" in ran and baselines:
            out.append((row_label("Ours-CF", sem), baselines))
        out += [(row_label(m, sem), [row_label("RandomExp", sem)]) for m in ("Ours-PP", "Ours-DEF", "Oracle") if {m, "RandomExp"} <= ran]
        if {"Ours-CF", "Oracle"} <= ran:
            out.append((row_label("Ours-CF", sem), [row_label("Oracle", sem)]))
        for base in ("SSCExp", "SemExp"):  # the paper's SSCNav and SemExp baselines
            if {"Ours-CF", base} <= ran:
                out.append((row_label("Ours-CF", sem), [row_label(base, sem)]))
        if {"Ours-DEF", "Ours-DEF-oracle"} <= ran:  # the learned door classifier against the door masks
            out.append((row_label("Ours-DEF", sem), [row_label("Ours-DEF-oracle", sem)]))
    return out


def figure_ids(cfg: EvalConfig, episodes: list[EpisodeSpec]) -> tuple[int, ...]:
    """The episodes that get figures: cfg.figure_episodes, or the first episode of each of
    the first `cfg.figures` houses (figures of different houses)."""
    if cfg.figure_episodes:
        return tuple(cfg.figure_episodes)
    seen, out = set(), []
    for e in episodes:
        if e.house_seed not in seen and len(out) < cfg.figures:
            seen.add(e.house_seed)
            out.append(e.episode_id)
    return tuple(out)


def figure_paths(cfg: EvalConfig, episodes: list[EpisodeSpec], folder: Path, shown_as: str) -> list[str]:
    """'<shown_as>/<stem>' of this run's figures found in `folder`/figures (an earlier run
    into the folder may have left others)."""
    ids = set(figure_ids(cfg, episodes))
    stems = [figure_name(j[0], e) for j in jobs(cfg) if j[0] in cfg.figure_methods for e in episodes if e.episode_id in ids]
    return [f"{shown_as}/{n}" for n in stems if (Path(folder) / "figures" / f"{n}.mp4").exists()]


def runs_line(n_runs: int, sessions: Sequence[Mapping]) -> str:
    """The Setup line of how the runs were done: minutes, worker processes, episodes per
    hour, over the sessions of the records file that ended (an interrupted session's
    runs are in the records, not in the time)."""
    timed = [s for s in sessions if s.get("runs")]
    n_timed, wall_s = sum(int(s["runs"]) for s in timed), sum(float(s["wall_s"]) for s in timed)
    def host(s: Mapping) -> str:
        if s.get("backend", "local") != "local":
            return "Ray tasks"
        net = {True: ", networks in bf16", False: ", networks in fp32"}.get(s.get("network_bf16"), "")  # older records: unsaid
        return f"{s['workers']} worker process(es){net}"

    how = " / ".join(dict.fromkeys(host(s) for s in timed)) or "no session"
    rate = f"{3600 * n_timed / wall_s:.0f} episodes per hour" if wall_s > 0 else "episodes per hour unknown"
    if len(timed) <= 1 and n_timed == n_runs:
        return f"- {n_runs} episode runs in {wall_s / 60:.1f} min on {how}: {rate}"
    untimed = n_runs - n_timed
    return (f"- {n_runs} episode runs" + (f" over {len(timed)} sessions (a resumed or merged evaluation)" if len(timed) > 1 else "")
            + f": {n_timed} timed, in {wall_s / 60:.1f} min on {how}: {rate}"
            + (f"; {untimed} from interrupted sessions, not timed" if untimed else ""))


def floor_names(cfg: EvalConfig) -> list[str]:
    """Every floor of a scan suite's directory, by house key, as "<path under scenes_dir>#<floor>"."""
    root = cfg.suite.scenes_dir
    return [f"{Path(path).relative_to(root).as_posix()}#{floor}" for path, floor in scan_floors(root)]


def where_line(cfg: EvalConfig, episodes: Sequence[EpisodeSpec]) -> str:
    """Which houses the episodes are in: procedural seeds, or the scan floors by name (and
    those of the suite's floors that hold no episode)."""
    if cfg.suite.scenes_dir:
        names = floor_names(cfg)
        have = {e.house_seed for e in episodes}
        keys = sorted(have)
        shown = ", ".join(names[k] for k in keys[:6]) + (f", ... ({len(keys) - 6} more)" if len(keys) > 6 else "")
        total = cfg.suite.num_houses
        empty = [names[k] for k in range(cfg.suite.first_house, cfg.suite.first_house + total) if k not in have]
        none = (f"; {total - len(keys)} of its {total} floors yield no episode (no findable goal with a start "
                f">= {cfg.suite.success_distance_m + cfg.suite.min_start_margin_m:g} m from it): "
                + ", ".join(empty)) if empty else ""
        return f"{len(keys)} scan floors of {cfg.suite.scenes_dir} ({shown}){none}"
    seeds = [e.house_seed for e in episodes]
    return f"{len(set(seeds))} {cfg.suite.split} houses of the {cfg.suite.world} world (seeds {min(seeds)}..{max(seeds)})"


def suite_report(cfg: EvalConfig, runs: Runs, episodes: list[EpisodeSpec], exports: Mapping[str, dict], *, command: str,
                 sessions: Sequence[Mapping], figures: Sequence[str] = (), wall_s: float = 0.0,
                 extra_results: Mapping | None = None) -> dict:
    """Write results.json and report.md under cfg.out; returns the summary, the paired
    differences, table IV's milliseconds, `wall_s` and the records. `exports`: folder ->
    records.export_entry; `figures`: paths of figure stems (MP4 + PNG) to list."""
    labels = [j[0] for j in jobs(cfg)]
    summary = summarize(runs.records, labels)
    diffs = []
    for ours, against in comparisons(cfg.methods, cfg.semantics):
        diffs += paired_differences(runs.records, ours, against)
    sections: dict[str, str] = {}
    n_runs = len(runs.records)
    trained = exports.get(cfg.export, {}).get("provenance", {}).get("command", "?")
    nav, st = cfg.navigator, cfg.navigator.stall
    sections["Setup"] = "\n".join([
        f"- command: `{command}`",
        f"- {len(episodes)} episodes in {where_line(cfg, episodes)}, the same for every row; "
        f"start >= {cfg.suite.min_start_margin_m} m (geodesic) outside the {cfg.suite.success_distance_m} m success region; "
        f"at most {cfg.suite.max_steps} steps; goals have an instance reaching >= {cfg.suite.min_band_overlap_m} m "
        "into the semantic band (navigator/eval/episodes.py), l is measured to the nearest such instance",
        f"- export: `{cfg.export}`" + (f" (trained: {trained})" if cfg.export in exports else ""),
        f"- distance from bins: {nav.bin_value}; prediction every {nav.predict_every_steps} step(s)"
        + (f"; smoothed with a {nav.value_smoothing_m} m Gaussian" if nav.value_smoothing_m else "")
        + ("; each cell keeps its latest prediction after the window has moved off it" if nav.keep_predictions else "")
        + (f"; {next(m for m, s in METHODS.items() if s == st.fallback)} for {st.fallback_steps} steps when the explored area grew < "
           f"{st.min_gain_m2:g} m^2 in {st.window_steps} steps" if st.window_steps else "")
        + ("; single-frame sightings of the goal verified" if nav.verify_sightings else ""),
        (f"- Ours-DEF's door classifier: `{cfg.door_export}` (learned, model/door_net.py, trained on doors within 3 m); "
         "Ours-DEF-oracle's: the world's door masks (any door in view, up to the 5 m depth range), on the same seeds"
         if cfg.door_export else "- Ours-DEF's door classifier is an oracle (the world's door masks), not a learned model (no --door-export)"),
        runs_line(n_runs, sessions),
    ])
    main_export = cfg.export if cfg.export in runs.confusion else next(iter(runs.confusion), None)
    if main_export is not None:
        part = partition_of(exports[main_export]) or SPEC.default_partition_m
        sections["Distance prediction during navigation (table I)"] = (
            f"Bins of `{main_export}` on B_exp of the local map against the ground truth, all six targets, "
            f"every {cfg.confusion_every_steps} steps of the detector rows.\n\n" + table_i_markdown(runs.confusion[main_export], part)
        )
    if cfg.ablation:
        rows = []
        for folder in cfg.ablation:
            label = next(j[0] for j in jobs(cfg) if j[3] == folder and j[0].startswith("CF["))
            m = exports[folder]["provenance"].get("metrics", {})
            cell = summary["cells"].get(label, {}).get("average", {})
            part = partition_of(exports[folder])
            rows.append({
                "variant": label[3:-1], "partition": "regression" if part is None else str(list(part)).replace("'", ""),
                "mean_precision": m.get("val_mean_precision"), "mean_recall": m.get("val_mean_recall"),
                "success": cell.get("success"), "spl": cell.get("spl"),
            })
        sections["Ablation of the distance partition (table III)"] = (
            "Validation precision / recall of each export, and Ours-CF navigation with it (detector semantics).\n\n"
            + table_iii_markdown(rows)
        )
    tm = timing_ms(runs.timing_ms, "Ours-CF")
    if tm:
        workers = " / ".join(dict.fromkeys(str(s["workers"]) for s in sessions if s.get("runs"))) or "?"
        sections["Timing (table IV)"] = (
            "Per step, Ours-CF, measured inside the evaluation (one torch thread per worker process, "
            f"{workers} processes on this machine); `distnav bench nav` measures one process alone.\n\n"
            + timing_markdown({k: v for k, v in tm.items() if not k.startswith("simulator")})
            + f"\nRendering, detector and bookkeeping of the evaluator add {tm['simulator + evaluator']:.1f} ms per step.\n"
        )
    if figures:
        sections["Figures"] = "\n".join(f"- `{p}.mp4` and `{p}.png`" for p in figures)
    write_report(Path(cfg.out), runs.records, summary, diffs, extra_sections=sections, title="ObjectNav evaluation",
                 extra_results={"timing_ms": tm, "wall_s": wall_s, "eval_config": asdict(cfg), "sessions": list(sessions),
                                **(extra_results or {})})
    return {"summary": summary, "diffs": diffs, "timing_ms": tm, "wall_s": wall_s, "records": runs.records}
