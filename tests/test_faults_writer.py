"""Faults of the writer, with real processes and real SIGKILLs: two generators on one store,
the generator killed under its workers, a creation killed half-way, a stale lock file, a
store an older version left half-created. Each ends in a named error or an intact store
that a rerun finishes to the same bytes as an uninterrupted run (datagen/dataset/lock.py).

The kills are made deterministic by gates, not sleeps: a wrapper script (run as the main
module, so spawned workers run it too) holds every shard but the first until a file
exists, or SIGKILLs its own process at the Nth array of the store's creation.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import zarr

from datagen.dataset.generate import DataGenConfig, _shard_task, main, prepare_store, run
from datagen.dataset.lock import OrphanedWorkerError, StoreFolderError, StoreLock, StoreLockedError, lock_path
from datagen.dataset.store import StoreLayout, create_store, open_store

REPO = Path(__file__).resolve().parents[1]
TINY = DataGenConfig(world="small", num_shards=3, episodes_per_shard=1, steps_per_episode=8, sample_every_steps=8)

# shard 0 runs; the others wait for the gate file (in whichever process runs them)
GATED = """
import os, sys, time
from pathlib import Path
import datagen.dataset.generate as g

_gate, _generate = Path(os.environ["DISTNAV_TEST_GATE"]), g.generate_shard

def _gated(cfg, shard, mapper_cfg=None):
    while shard > 0 and not _gate.exists():
        time.sleep(0.01)
    return _generate(cfg, shard, mapper_cfg)

g.generate_shard = _gated
if __name__ == "__main__":
    g.main(sys.argv[1:])
"""

# SIGKILL this process at the 3rd array the store's creation makes (or, failing that, once
# create_store returns, before the store is moved into place)
KILLED_IN_CREATION = """
import os, signal, sys
import zarr
import datagen.dataset.lock as lock
import datagen.dataset.generate as g

_create_array, _create_store, _arrays = zarr.Group.create_array, lock.create_store, [0]

def _dying_array(self, *a, **k):
    _arrays[0] += 1
    if _arrays[0] == 3:
        os.kill(os.getpid(), signal.SIGKILL)
    return _create_array(self, *a, **k)

def _dying_store(*a, **k):
    _create_store(*a, **k)
    os.kill(os.getpid(), signal.SIGKILL)

zarr.Group.create_array, lock.create_store = _dying_array, _dying_store
g.main(sys.argv[1:])
"""


def flags(out: Path, cfg: DataGenConfig, workers: int) -> list[str]:
    args = ["--out", str(out), "--workers", str(workers)]
    for k, v in dataclasses.asdict(cfg).items():
        args += [f"--{k.replace('_', '-')}", str(v)]
    return args


def start(script: str, tmp_path: Path, out: Path, cfg: DataGenConfig, workers: int, gate: Path | None = None) -> subprocess.Popen:
    path = tmp_path / "wrapper.py"
    path.write_text(script)
    env = {**os.environ, "PYTHONPATH": str(REPO), "DISTNAV_TEST_GATE": str(gate or tmp_path / "no-gate")}
    with open(tmp_path / "wrapper.log", "w") as log:  # a file, not a pipe nobody reads
        return subprocess.Popen([sys.executable, str(path), *flags(out, cfg, workers)], cwd=REPO, env=env,
                                stdout=subprocess.DEVNULL, stderr=log)


def wait_for(cond: Callable[[], bool], what: str, timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


def complete_count(out: Path) -> int:
    try:
        return int(zarr.open_group(str(out), mode="r")["complete"][...].sum())
    except Exception:  # not created yet, or being created
        return 0


def proc_stat(pid: int) -> tuple[int, str] | None:
    """(parent pid, state) of a process from /proc, None when it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2 :].split()
    return int(fields[1]), fields[0]


def alive(pid: int) -> bool:
    s = proc_stat(pid)
    return s is not None and s[1] not in ("Z", "X")  # a zombie waits only for its reaper


def workers_of(pid: int) -> list[int]:
    """The multiprocessing workers (spawn_main) that `pid` started."""
    out = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit() and (proc_stat(int(p.name)) or (0, ""))[0] == pid:
            try:
                if b"spawn_main" in (p / "cmdline").read_bytes():
                    out.append(int(p.name))
            except OSError:
                pass
    return out


def files_of(store: Path) -> dict[str, bytes]:
    return {str(p.relative_to(store)): p.read_bytes() for p in sorted(store.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """TINY made in one uninterrupted run."""
    out = tmp_path_factory.mktemp("reference") / "ref.zarr"
    run(out, TINY, workers=1, progress=False)
    return out


def assert_same_store(out: Path, reference: Path) -> None:
    a, b = files_of(out), files_of(reference)
    assert a.keys() == b.keys()
    assert [k for k in a if a[k] != b[k]] == []
    assert open_store(out)["complete"][...].all()


def test_a_second_generator_fails_at_once_naming_the_holder(tmp_path):
    out, gate = tmp_path / "s.zarr", tmp_path / "gate"
    first = start(GATED, tmp_path, out, TINY, workers=1, gate=gate)
    try:
        wait_for(lambda: complete_count(out) >= 1, "the first generator's first shard")
        holder = json.loads(lock_path(out).read_text())
        assert holder["pid"] == first.pid and holder["host"] == socket.gethostname() and "--out" in holder["command"]
        with pytest.raises(SystemExit) as e:
            main(flags(out, TINY, workers=1))
        msg = str(e.value.code)
        for s in (f"store {out} is being written by another generator", f"pid {first.pid}", f"host {socket.gethostname()}",
                  f"started {holder['started']}", f"lock file is {lock_path(out)}"):
            assert s in msg, (s, msg)
        with pytest.raises(StoreLockedError, match=f"pid {first.pid}"):
            run(out, TINY, progress=False)
        assert complete_count(out) == 1 and not list(tmp_path.glob("s.zarr.creating-*"))  # the second wrote nothing
    finally:
        first.kill()  # SIGKILL: the kernel frees its lock
        first.wait()
    assert run(out, TINY, progress=False)["shards_this_run"] == 2
    assert lock_path(out).read_text() == ""  # released at the end


def test_killing_the_generator_kills_its_workers_and_the_rerun_gives_the_same_bytes(tmp_path, reference):
    """kill -9 on the main process of `--workers 2`: both workers (held at shards 1 and 2)
    die with it, none flags a shard after it, and a rerun resumes to the reference bytes."""
    out, gate = tmp_path / "s.zarr", tmp_path / "gate"
    proc = start(GATED, tmp_path, out, TINY, workers=2, gate=gate)
    try:
        wait_for(lambda: complete_count(out) >= 1, "shard 0")
        wait_for(lambda: len(workers_of(proc.pid)) == 2, "two workers")
        workers = workers_of(proc.pid)
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(timeout=60) == -signal.SIGKILL
        wait_for(lambda: not any(alive(w) for w in workers), "the workers to die with their parent", timeout_s=30)
        gate.touch()  # had a worker survived, it would now generate and flag shards 1 and 2
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert complete_count(out) == 1
    summary = run(out, TINY, workers=1, progress=False)  # the stale lock blocks nothing
    assert summary["shards_this_run"] == 2
    assert_same_store(out, reference)


def test_the_watchdog_alone_ends_a_worker_whose_parent_died(tmp_path):
    """Where Linux's parent-death signal is not armed, the watchdog thread ends the worker."""
    grandchild = (
        "import os, time; import datagen.dataset.lock as L; L._die_with_parent = lambda: False; "
        "L.worker_init(os.getppid()); print('armed', flush=True); time.sleep(300)"
    )
    middle = (
        "import subprocess, sys, time; "
        f"c = subprocess.Popen([sys.executable, '-c', {grandchild!r}], stdout=subprocess.PIPE, text=True); "
        "assert c.stdout.readline().strip() == 'armed'; print(c.pid, flush=True); time.sleep(300)"
    )
    proc = subprocess.Popen([sys.executable, "-c", middle], stdout=subprocess.PIPE, text=True, cwd=REPO,
                            env={**os.environ, "PYTHONPATH": str(REPO)})
    try:
        worker = int(proc.stdout.readline())
        assert alive(worker)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
        wait_for(lambda: not alive(worker), "the watched worker to exit", timeout_s=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_an_orphaned_worker_writes_nothing(tmp_path):
    """A worker checks that its generator is alive before the GT and before the flag."""
    out = tmp_path / "s.zarr"
    with StoreLock(out):
        prepare_store(out, TINY)
    not_my_parent = os.getpid()
    with pytest.raises(OrphanedWorkerError, match=f"generator \\(pid {not_my_parent}\\) is gone"):
        _shard_task(str(out), dataclasses.asdict(TINY), 0, owner_pid=not_my_parent)
    root = open_store(out)
    assert not root["complete"][...].any() and len(root["gt"]) == 0


def test_a_creation_killed_half_way_is_resumed(tmp_path, reference):
    out = tmp_path / "s.zarr"
    proc = start(KILLED_IN_CREATION, tmp_path, out, TINY, workers=1)
    assert proc.wait(timeout=120) == -signal.SIGKILL, (tmp_path / "wrapper.log").read_text()[-3000:]
    assert not out.exists()  # atomic: no half store at --out
    leftovers = list(tmp_path.glob("s.zarr.creating-*"))
    assert [p.name for p in leftovers] == [f"s.zarr.creating-{proc.pid}"]
    assert json.loads(lock_path(out).read_text())["pid"] == proc.pid  # a stale lock file
    run(out, TINY, progress=False)
    assert not list(tmp_path.glob("s.zarr.creating-*"))
    assert_same_store(out, reference)


def test_a_stale_lock_file_does_not_block(tmp_path, reference):
    out = tmp_path / "s.zarr"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    lock_path(out).write_text(json.dumps({"pid": dead.pid, "host": socket.gethostname(), "started": "2026-01-01T00:00:00", "command": "x"}))
    run(out, TINY, progress=False)
    assert lock_path(out).read_text() == ""
    assert_same_store(out, reference)


def half_created(out: Path) -> None:
    """A store as the version before atomic creation (format version 1) left it when killed
    during creation: root attributes and the per-sample arrays, no `complete`, no `gt`."""
    create_store(out, StoreLayout(TINY.num_shards, TINY.samples_per_shard), {})
    zarr.open_group(str(out), mode="r+").attrs["format_version"] = 1
    for member in ("complete", "gt", "integrity"):
        if (out / member).exists():
            shutil.rmtree(out / member)


def test_a_store_left_half_created_by_an_older_version_is_recreated(tmp_path, reference):
    out = tmp_path / "s.zarr"
    half_created(out)
    with pytest.raises(KeyError, match="complete"):  # what every rerun met before
        zarr.open_group(str(out), mode="r")["complete"]
    run(out, TINY, progress=False)
    assert_same_store(out, reference)


def test_a_half_created_store_that_holds_data_is_refused_untouched(tmp_path):
    out = tmp_path / "s.zarr"
    half_created(out)
    chunk = out / "maps" / "c" / "0" / "0"
    chunk.parent.mkdir(parents=True)
    chunk.write_bytes(b"someone's data")
    before = files_of(out)
    with pytest.raises(StoreFolderError, match=r"left half-created \(it lacks \['complete', 'gt'\]\) yet holds 1 data files"):
        run(out, TINY, progress=False)
    assert files_of(out) == before
