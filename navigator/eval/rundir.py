"""The folder of an evaluation run (`--out`): which files are the run's, whether a new run
may start there, the lock that keeps one writer in it.

A run's files are RUN_FILES: episodes.json, records.jsonl, results.json, report.md, figures/
and config.yaml. An `--out` that holds a records file of the same identity resumes it
(navigator/eval/records.py); any other non-empty `--out` is refused (OutDirConflict, with
what differs), unless `--overwrite`, which removes RUN_FILES and nothing else. While a run
writes, it holds an exclusive flock on the folder itself: a second evaluator (or merge)
into the same folder fails at once (OutDirLocked) instead of interleaving lines.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import sys
from pathlib import Path

from navigator.eval.records import RECORDS_FILE

RUN_FILES = ("episodes.json", RECORDS_FILE, "results.json", "report.md", "figures", "config.yaml")


class OutDirConflict(FileExistsError):
    """--out holds another run's results (other settings, or files of no run to resume)."""


class OutDirLocked(RuntimeError):
    """Another process writes into this --out now."""


def entries(out: Path) -> tuple[list[str], list[str]]:
    """(run files present, other entries) of folder `out`; ([], []) where it is missing."""
    out = Path(out)
    if not out.exists():
        return [], []
    if not out.is_dir():
        raise NotADirectoryError(f"--out {out} is a file, not a folder")
    names = sorted(p.name for p in out.iterdir())
    return [n for n in RUN_FILES if n in names], [n for n in names if n not in RUN_FILES and not n.startswith(".")]


def clear_run(out: Path, what: str = "--overwrite") -> list[str]:
    """Remove the run files of `out` (RUN_FILES only); returns their names."""
    out = Path(out)
    gone, _ = entries(out)
    for name in gone:
        p = out / name
        shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
    for tmp in out.glob(".*.tmp"):  # a write_atomic interrupted before its rename
        tmp.unlink()
    if gone:
        print(f"[eval] {what}: removed {', '.join(gone)} of the previous run in {out}", file=sys.stderr)
    return gone


class OutDirLock:
    """An exclusive, non-blocking flock on the folder `out` (made if missing), held until
    release(); the kernel drops it when the process dies, so a killed run never leaves a
    stale lock."""

    def __init__(self, out: Path, job: str = "evaluation"):
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self._fd: int | None = os.open(self.out, os.O_RDONLY)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self._fd)
            self._fd = None
            raise OutDirLocked(f"--out {self.out} is in use by another {job} right now (it holds the folder's lock); "
                               "wait for it to end or choose another --out") from None

    def release(self) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> OutDirLock:
        return self

    def __exit__(self, *exc) -> None:
        self.release()
