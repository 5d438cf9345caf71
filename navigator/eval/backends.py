"""Where an evaluation's houses run: in this process, over spawned local processes, or as
Ray tasks; in every case each finished episode run reaches the caller at once.

    run_houses(cfg, tasks, figure_ids, on_result, backend="local")

`tasks` are (house seed, its episodes, the (row, episode id) runs to skip). One task per
house (a worker loads a house once for all its runs); the worker streams each
EpisodeResult as it ends: through a multiprocessing SimpleQueue (local processes, written
synchronously, so nothing waits in a buffer) or a Ray queue actor, and also returns them
all, so a result is never lost between the two (the caller sees each once, in the order
they come, through `on_result`). Local workers watch their parent and exit when it dies: a
killed evaluator leaves no process writing figures into its folder.
"""

from __future__ import annotations

import os
import queue
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context

from datagen.dataset.lock import worker_init
from navigator.eval.episodes import EpisodeSpec
from navigator.eval.runner import EpisodeResult, EvalConfig, _init_worker, iter_house

HouseTask = tuple[int, list[EpisodeSpec], frozenset[tuple[str, int]]]
BACKENDS = ("local", "ray")
_POLL_S = 0.1
_stream = None  # this worker process's queue to the evaluator (set by _init_pool_worker)


def _init_pool_worker(stream, parent_pid: int) -> None:
    """A pool worker: dies with the evaluator (PR_SET_PDEATHSIG on Linux, and a watchdog
    thread everywhere: datagen.dataset.lock.worker_init), so none is left writing figures."""
    global _stream
    worker_init(parent_pid)
    _init_worker()
    _stream = stream


def _pool_house(cfg: EvalConfig, seed: int, eps: list[EpisodeSpec], fig: tuple[int, ...], skip) -> list[EpisodeResult]:
    out = []
    for r in iter_house(cfg, seed, eps, fig, skip):
        _stream.put(r)
        out.append(r)
    return out


def _ray_house(cfg: EvalConfig, seed: int, eps: list[EpisodeSpec], fig: tuple[int, ...], skip, stream) -> list[EpisodeResult]:
    _init_worker()
    out = []
    for r in iter_house(cfg, seed, eps, fig, skip):
        stream.put(r)
        out.append(r)
    return out


def run_houses(cfg: EvalConfig, tasks: list[HouseTask], figure_ids: tuple[int, ...], on_result: Callable[[EpisodeResult], None],
               backend: str = "local", address: str | None = None) -> None:
    """Run every task; `on_result` gets each EpisodeResult once, as soon as it is back. A
    worker's exception is raised here, once the houses under way have ended (their results,
    and the failed house's before its error, have been passed on; houses not started are
    not run)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
    seen: set[tuple[str, int]] = set()

    def take(r: EpisodeResult) -> None:
        if r.key not in seen:
            seen.add(r.key)
            on_result(r)

    if not tasks:
        return
    if backend == "ray":
        _run_ray(cfg, tasks, figure_ids, take, address)
    elif cfg.workers == 1:
        _init_worker()
        for seed, eps, skip in tasks:
            for r in iter_house(cfg, seed, eps, figure_ids, skip):
                take(r)
    else:
        _run_pool(cfg, tasks, figure_ids, take)


def _run_pool(cfg: EvalConfig, tasks: list[HouseTask], figure_ids: tuple[int, ...], take: Callable[[EpisodeResult], None]) -> None:
    ctx = get_context("spawn")
    stream = ctx.SimpleQueue()
    pool = ProcessPoolExecutor(min(cfg.workers, len(tasks)), mp_context=ctx, initializer=_init_pool_worker,
                               initargs=(stream, os.getpid()))
    failure: BaseException | None = None
    try:
        pending = {pool.submit(_pool_house, cfg, seed, eps, figure_ids, skip) for seed, eps, skip in tasks}
        while pending:
            while not stream.empty():
                take(stream.get())
            done, pending = wait(pending, timeout=_POLL_S, return_when=FIRST_COMPLETED)
            for f in done:
                if f.cancelled():
                    continue
                if f.exception() is not None:  # the houses under way still finish and are kept
                    failure = failure or f.exception()
                    for p in pending:
                        p.cancel()
                    continue
                for r in f.result():
                    take(r)
        while not stream.empty():
            take(stream.get())  # a failed house's runs before its error
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    if failure is not None:
        raise failure


def _run_ray(cfg: EvalConfig, tasks: list[HouseTask], figure_ids: tuple[int, ...], take: Callable[[EpisodeResult], None],
             address: str | None) -> None:
    import ray
    from ray.util.queue import Queue

    if not ray.is_initialized():
        ray.init(address=address, num_cpus=None if address else cfg.workers, include_dashboard=False, log_to_driver=False)
    stream = Queue(actor_options={"num_cpus": 0})
    task = ray.remote(num_cpus=1)(_ray_house)
    try:
        pending = [task.remote(cfg, seed, eps, figure_ids, skip, stream) for seed, eps, skip in tasks]
        while pending:
            try:
                take(stream.get(timeout=_POLL_S))
            except queue.Empty:
                pass
            done, pending = ray.wait(pending, num_returns=len(pending), timeout=0)
            for ref in done:
                for r in ray.get(ref):
                    take(r)
    finally:
        stream.shutdown()
