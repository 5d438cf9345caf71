"""`distnav eval`: every method on the same ObjectNav episodes in held-out houses, one report.

    distnav eval --config navigator/configs/default.yaml       # = python -m navigator.eval.evaluate ...
    distnav eval --export data/exports/shipped --out data/eval/default
        [--houses 12] [--episodes-per-house 3] [--workers 2] [--methods Ours-CF FrontierExp]
        [--semantics detector gt] [--ablation data/ablate/*/export] [--figures 2]
        [--figure-episodes 7 --figure-methods Ours-CF Oracle]   # figures of a chosen episode
        [--backend ray --address auto]                      # one task per house on a Ray cluster

What runs is in navigator/eval/runner.py (methods, success, SPL), the episodes in
navigator/eval/episodes.py. Houses are spread over spawned processes (one torch thread each).
Outputs under --out: episodes.json (the fixed episode list), results.json (every record,
the summary, the paired differences, timing), report.md (table II with bootstrap 95%
intervals and episode counts, Ours-CF against the baselines with paired-bootstrap
intervals, table I measured during navigation, table III for --ablation exports, table IV
timing and episodes per hour), figures/ (an MP4 and a PNG strip per figure episode),
config.yaml (the settings resolved from --config and the flags: `--config` it to rerun).
"""

from __future__ import annotations

import sys
import time
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, replace
from multiprocessing import get_context
from pathlib import Path

from tqdm import tqdm

from datagen.spec import SPEC
from datagen.stage_cli import invocation, save_config, stage_parser
from navigator.agent.config import NavigatorConfig
from navigator.agent.record import TIMING_STAGES
from navigator.eval.episodes import EpisodeSpec, SuiteConfig, make_episodes, save_episodes
from navigator.eval.report import (
    paired_differences,
    summarize,
    table_i_markdown,
    table_iii_markdown,
    timing_markdown,
    write_report,
)
from navigator.eval.runner import METHODS, SEMANTICS, EvalConfig, Runs, _init_worker, figure_name, jobs, row_label, run_house


def _check_exports(cfg: EvalConfig) -> dict[str, dict]:
    """Load every export once here, so a bad one fails before any episode runs."""
    from model.export import load_export

    folders = ([cfg.export] if any(m.startswith("Ours") for m in cfg.methods) else []) + list(cfg.ablation)
    out = {}
    for f in folders:
        _, ec = load_export(f)
        out[f] = {"partition_m": ec.partition_m, "provenance": ec.provenance}
    return out


def _figure_ids(episodes: list[EpisodeSpec], count: int) -> tuple[int, ...]:
    """The first episode of the first `count` houses: figures of different houses."""
    seen, out = set(), []
    for e in episodes:
        if e.house_seed not in seen and len(out) < count:
            seen.add(e.house_seed)
            out.append(e.episode_id)
    return tuple(out)


def _merge(parts: list[Runs]) -> Runs:
    total = Runs()
    timing: dict[str, float] = defaultdict(float)
    for p in parts:
        total.records += p.records
        for k, v in p.confusion.items():
            total.confusion[k] = total.confusion.get(k, 0) + v
        for k, v in p.timing_ms.items():
            timing[k] += v
    total.timing_ms = dict(timing)
    total.records.sort(key=lambda r: (r["method"], r["episode_id"]))
    return total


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


def evaluate(cfg: EvalConfig, progress: bool = True, backend: str = "local", address: str | None = None) -> dict:
    """Run the suite: houses over `cfg.workers` local processes, or over a Ray cluster
    (backend "ray", `address` "auto" or host:port; one task per house)."""
    if backend not in ("local", "ray"):
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    out = Path(cfg.out)
    exports = _check_exports(cfg)
    t0 = time.perf_counter()
    episodes = make_episodes(cfg.suite)
    if not episodes:
        raise ValueError(f"suite {cfg.suite} has no episode (no house with a reachable goal category)")
    save_episodes(out / "episodes.json", cfg.suite, episodes)
    by_house: dict[int, list[EpisodeSpec]] = defaultdict(list)
    for e in episodes:
        by_house[e.house_seed].append(e)
    fig = tuple(cfg.figure_episodes) or _figure_ids(episodes, cfg.figures)
    unknown = sorted(set(fig) - {e.episode_id for e in episodes})
    if unknown:
        raise ValueError(f"figure episodes {unknown} are not in the suite (ids 0..{len(episodes) - 1}, see {out / 'episodes.json'})")
    parts: list[Runs] = []
    bar = tqdm(total=len(episodes), desc="episodes (all methods)", unit="ep", disable=not progress)
    if backend == "ray":
        import ray

        if not ray.is_initialized():
            ray.init(address=address, num_cpus=None if address else cfg.workers, include_dashboard=False, log_to_driver=False)
        task = ray.remote(num_cpus=1)(_ray_house)
        pending = {task.remote(cfg, seed, eps, fig): len(eps) for seed, eps in by_house.items()}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            parts.append(ray.get(ready[0]))
            bar.update(pending.pop(ready[0]))
    elif cfg.workers == 1:
        _init_worker()
        for seed, eps in by_house.items():
            parts.append(run_house(cfg, seed, eps, fig))
            bar.update(len(eps))
    else:
        with ProcessPoolExecutor(cfg.workers, mp_context=get_context("spawn"), initializer=_init_worker) as pool:
            futs = {pool.submit(run_house, cfg, seed, eps, fig): len(eps) for seed, eps in by_house.items()}
            for f in as_completed(futs):
                parts.append(f.result())
                bar.update(futs[f])
    bar.close()
    wall_s = time.perf_counter() - t0
    runs = _merge(parts)
    return report(cfg, runs, episodes, exports, wall_s, fig)


def _ray_house(cfg: EvalConfig, seed: int, eps: list[EpisodeSpec], fig: tuple[int, ...]) -> Runs:
    _init_worker()
    return run_house(cfg, seed, eps, fig)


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
    return out


def report(cfg: EvalConfig, runs: Runs, episodes: list[EpisodeSpec], exports: dict, wall_s: float,
           figure_ids: tuple[int, ...] = ()) -> dict:
    labels = [j[0] for j in jobs(cfg)]
    summary = summarize(runs.records, labels)
    diffs = []
    for ours, against in comparisons(cfg.methods, cfg.semantics):
        diffs += paired_differences(runs.records, ours, against)
    sections: dict[str, str] = {}
    cmd = invocation("navigator.eval.evaluate")  # a command line, or the function called from Python
    if not (cmd.startswith("distnav") or "evaluate" in sys.argv[0]):
        cmd = "navigator.eval.evaluate.evaluate()"
    n_runs = len(runs.records)
    sections["Setup"] = "\n".join([
        f"- command: `{cmd}`",
        f"- {len(episodes)} episodes in {len({e.house_seed for e in episodes})} {cfg.suite.split} houses "
        f"(seeds {min(e.house_seed for e in episodes)}..{max(e.house_seed for e in episodes)}), the same for every row; "
        f"start >= {cfg.suite.min_start_margin_m} m (geodesic) outside the {cfg.suite.success_distance_m} m success region; "
        f"at most {cfg.suite.max_steps} steps; goals have an instance reaching >= {cfg.suite.min_band_overlap_m} m "
        "into the semantic band (navigator/eval/episodes.py), l is measured to the nearest such instance",
        f"- export: `{cfg.export}`" + (f" (trained: {exports[cfg.export]['provenance'].get('command', '?')})" if cfg.export in exports else ""),
        f"- distance from bins: {cfg.navigator.bin_value}; prediction every {cfg.navigator.predict_every_steps} step(s)"
        + (f"; smoothed with a {cfg.navigator.value_smoothing_m} m Gaussian" if cfg.navigator.value_smoothing_m else "")
        + (f"; {next(m for m, s in METHODS.items() if s == st.fallback)} for {st.fallback_steps} steps when the explored area grew < "
           f"{st.min_gain_m2:g} m^2 in {st.window_steps} steps" if (st := cfg.navigator.stall).window_steps else "")
        + ("; single-frame sightings of the goal verified" if cfg.navigator.verify_sightings else ""),
        "- Ours-DEF's door classifier is an oracle (the world's door masks), not a learned model",
        f"- {n_runs} episode runs in {wall_s / 60:.1f} min on {cfg.workers} worker process(es): "
        f"{3600 * n_runs / wall_s:.0f} episodes per hour",
    ])
    main_export = cfg.export if cfg.export in runs.confusion else next(iter(runs.confusion), None)
    if main_export is not None:
        part = exports[main_export]["partition_m"] or SPEC.default_partition_m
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
            part = exports[folder]["partition_m"]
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
        sections["Timing (table IV)"] = (
            "Per step, Ours-CF, measured inside the evaluation (one torch thread per worker process, "
            f"{cfg.workers} processes on this machine); `distnav bench nav` measures one process alone.\n\n"
            + timing_markdown({k: v for k, v in tm.items() if not k.startswith("simulator")})
            + f"\nRendering, detector and bookkeeping of the evaluator add {tm['simulator + evaluator']:.1f} ms per step.\n"
        )
    # this run's figures only (an earlier run into the same folder may have left others)
    figs = [figure_name(lab, e) for lab in labels if lab in cfg.figure_methods for e in episodes if e.episode_id in figure_ids]
    figs = [n for n in figs if (Path(cfg.out) / "figures" / f"{n}.mp4").exists()]
    if figs:
        sections["Figures"] = "\n".join(f"- `figures/{n}.mp4` and `figures/{n}.png`" for n in figs)
    write_report(Path(cfg.out), runs.records, summary, diffs, extra_sections=sections, title="ObjectNav evaluation",
                 extra_results={"timing_ms": tm, "wall_s": wall_s, "eval_config": asdict(cfg)})
    return {"summary": summary, "diffs": diffs, "timing_ms": tm, "wall_s": wall_s, "records": runs.records}


def parser(prog: str | None = None):
    """The command line of `distnav eval`: the suite (which episodes), the methods, the
    navigator's settings, how to run; `--config` reads a YAML of them (navigator/configs/)."""
    ap = stage_parser(__doc__, prog)
    ap.add_argument("--export", default=EvalConfig.export, help="the export folder of the Ours-* rows (config.json + model.safetensors)")
    ap.add_argument("--out", default=EvalConfig.out, help="folder of episodes.json, results.json, report.md, figures/, config.yaml")
    ap.add_argument("--split", default=SuiteConfig.split, choices=["test", "val"], help="held-out house split")
    ap.add_argument("--first-house", type=int, default=SuiteConfig.first_house, help="first house index of the split")
    ap.add_argument("--houses", type=int, default=SuiteConfig.num_houses, help="houses, from --first-house on")
    ap.add_argument("--episodes-per-house", type=int, default=SuiteConfig.episodes_per_house, help="episodes per house (goal, start pose)")
    ap.add_argument("--max-steps", type=int, default=SuiteConfig.max_steps, help="the step budget of an episode (actions)")
    ap.add_argument("--seed", type=int, default=SuiteConfig.seed, help="seed of the episode draw (goals, start poses)")
    ap.add_argument("--workers", type=int, default=EvalConfig.workers, help="worker processes (one torch thread each); results do not depend on it")
    ap.add_argument("--backend", default="local", choices=["local", "ray"], help="local processes or a Ray cluster (one task per house)")
    ap.add_argument("--address", type=str | None, default=None, help="Ray cluster address (with --backend ray), e.g. auto")
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS), metavar="METHOD",
                    help=f"rows of table II, some of {list(METHODS)}")
    ap.add_argument("--semantics", nargs="+", default=list(SEMANTICS), choices=list(SEMANTICS), metavar="SEMANTICS",
                    help=f"semantic frames of the mapper: {list(SEMANTICS)} (gt: the -GT rows)")
    ap.add_argument("--ablation", nargs="*", default=[], help="export folders: Ours-CF (detector) with each, table III")
    nav, stall = NavigatorConfig(), NavigatorConfig().stall
    ap.add_argument("--bin-value", default=nav.bin_value, choices=["expected", "midpoint"],
                    help="how a bin prediction becomes metres: its expected value or the bin's midpoint")
    ap.add_argument("--value-smoothing-m", type=float, default=nav.value_smoothing_m,
                    help="Gaussian sigma (m) applied to the predicted distance before the strategies' argmin; 0: none")
    ap.add_argument("--predict-every", type=int, default=nav.predict_every_steps, help="steps between two predictions of the network")
    ap.add_argument("--stall-window-steps", type=int, default=stall.window_steps,
                    help=f"the stall fallback ({stall.fallback}) for --stall-fallback-steps when the explored area grew "
                         f"< {stall.min_gain_m2:g} m^2 over this many strategy steps (navigator/agent/stall.py); 0: never")
    ap.add_argument("--stall-fallback-steps", type=int, default=stall.fallback_steps, help="steps the stall fallback drives")
    ap.add_argument("--figures", type=int, default=EvalConfig.figures, help="episodes (first of the first houses) with an MP4 and a PNG strip")
    ap.add_argument("--figure-episodes", type=int, nargs="*", default=[], help="these episode ids instead (episodes.json)")
    ap.add_argument("--figure-methods", nargs="+", default=list(EvalConfig.figure_methods), metavar="ROW",
                    help="row labels that get figures, e.g. Ours-CF Oracle-GT")
    return ap


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = parser(prog)
    a = ap.parse_args(argv)
    try:
        suite = SuiteConfig(split=a.split, first_house=a.first_house, num_houses=a.houses, episodes_per_house=a.episodes_per_house,
                            max_steps=a.max_steps, seed=a.seed)
        nav = NavigatorConfig()
        nav = replace(nav, bin_value=a.bin_value, predict_every_steps=a.predict_every, value_smoothing_m=a.value_smoothing_m,
                      stall=replace(nav.stall, window_steps=a.stall_window_steps, fallback_steps=a.stall_fallback_steps))
        for f in [a.export, *a.ablation]:
            if not (Path(f) / "config.json").is_file() and (any(m.startswith("Ours") for m in a.methods) or f != a.export):
                raise ValueError(f"export {f}: no config.json there (train one with `distnav train`, or pass --export)")
        cfg = EvalConfig(export=a.export, out=a.out, suite=suite, methods=tuple(a.methods), semantics=tuple(a.semantics),
                         ablation=tuple(a.ablation), workers=a.workers, figures=a.figures, navigator=nav,
                         figure_episodes=tuple(a.figure_episodes), figure_methods=tuple(a.figure_methods))
    except ValueError as e:
        ap.error(str(e))
    res = evaluate(cfg, backend=a.backend, address=a.address)
    save_config(ap, a, Path(a.out) / "config.yaml")
    print((Path(a.out) / "report.md").read_text())
    print(f"[eval] {len(res['records'])} runs in {res['wall_s'] / 60:.1f} min -> {a.out}/report.md")


if __name__ == "__main__":
    main()
