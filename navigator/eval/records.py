"""The records file of an evaluation run: `<out>/records.jsonl`, one JSON object per line.

    {"kind": "run", "format": "distnav-eval-records", "version": 1, "identity": {...}}   # line 1
    {"kind": "episode", "record": {...}, "confusion_key": ..., "confusion": [[...]], "timing_ms": {...}}
    {"kind": "session", "runs": 12, "wall_s": 81.4, "workers": 2, "backend": "local", "network_bf16": false}

The first line is the run's identity (`run_identity`): the settings that decide its results
(the EvalConfig less `out` and `workers`), the exports' digests, the house ranges and the
episode list. Then one line per finished episode run (navigator.eval.runner.EpisodeResult:
its record, its table I counts and its table IV sums, so that a resumed run or a merge
rebuilds the report from the file alone), appended, flushed and fsync'd by the evaluator's
process as each result comes back; and a "session" line when an evaluator process ends its
runs (its wall-clock time, for the episodes per hour).

A kill can only tear the last line (each line is one write): `read_records` drops a last
line without its newline and says so; any other damage is a RecordsFileError naming the file
and line. The header is written atomically (a temporary file renamed), so a records file
always has one.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import sys
import typing
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from navigator.agent.config import DISTANCE_STRATEGIES
from navigator.eval.episodes import EpisodeSpec, recorded_suite
from navigator.eval.runner import METHODS, EpisodeResult, EvalConfig, jobs

RECORDS_FILE = "records.jsonl"
FORMAT, VERSION = "distnav-eval-records", 1
RUN_ONLY_SETTINGS = ("out", "workers")  # how a run is carried out, not what it measures


class RecordsFileError(ValueError):
    """A records file that cannot be read: names the file, the line and what is wrong."""


# ------------------------------------------------------------------------------ JSON

def _plain(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"cannot write {type(obj).__name__} to a records file: {obj!r:.80}")


def dumps(obj: Any) -> str:
    """One line of JSON (floats exact, inf as Infinity: Python's json reads it back)."""
    return json.dumps(obj, default=_plain, separators=(",", ":"))


def normalized(obj: Any) -> Any:
    """`obj` as it reads back from a records file (tuples as lists, numpy as Python)."""
    return json.loads(dumps(obj))


def config_from_json(cls: type, d: Mapping[str, Any], where: str = "settings") -> Any:
    """A (nested, frozen) config dataclass from its asdict() as JSON: lists become tuples
    where the field is a tuple; fields absent from `d` keep their defaults; validated by
    the dataclass. An unknown key or an invalid value is a ValueError naming it."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise ValueError(f"{where}: unknown setting(s) {unknown} for {cls.__name__}")
    kwargs = {}
    for name, value in d.items():
        hint = hints[name]
        if dataclasses.is_dataclass(hint) and isinstance(value, Mapping):
            value = config_from_json(hint, value, f"{where}.{name}")
        elif typing.get_origin(hint) is tuple and isinstance(value, list):
            value = tuple(value)
        kwargs[name] = value
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: {e}") from e


# -------------------------------------------------------------------------- identity

def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def export_entry(folder: str, partition_m: tuple[float, ...] | None, provenance: dict) -> dict:
    """What a run records of an export: its files' digests (a retrained export at the same
    path is another setting), its partition (null edges: inf) and provenance (the report's)."""
    f = Path(folder)
    return {
        "config_sha256": file_sha256(f / "config.json"), "weights_sha256": file_sha256(f / "model.safetensors"),
        "partition_m": None if partition_m is None else [None if math.isinf(v) else float(v) for v in partition_m],
        "provenance": provenance,
    }


def partition_of(entry: Mapping[str, Any]) -> tuple[float, ...] | None:
    p = entry.get("partition_m")
    return None if p is None else tuple(math.inf if v is None else float(v) for v in p)


def settings_of(cfg: EvalConfig) -> dict:
    """The settings that decide a run's results: the EvalConfig less RUN_ONLY_SETTINGS."""
    d = asdict(cfg)
    for k in RUN_ONLY_SETTINGS:
        d.pop(k)
    if not d["suite"]["scenes_dir"]:  # procedural suites read as they did before scans could be scored
        d["suite"].pop("scenes_dir")
    for key in ("door_export", "ssc_export", "semexp_export"):  # and runs without these models as before they existed
        if not d[key]:
            d.pop(key)
    return normalized(d)


def run_identity(cfg: EvalConfig, exports: Mapping[str, dict], episodes: list[EpisodeSpec]) -> dict:
    """The first line of a records file: what a resumed run must share with it."""
    s = cfg.suite
    return normalized({
        "settings": settings_of(cfg), "exports": dict(exports), "house_ranges": [[s.split, s.first_house, s.num_houses]],
        "episodes": [e.to_json() for e in episodes],
    })


def eval_config(identity: Mapping[str, Any], out: str, where: str) -> EvalConfig:
    """The EvalConfig of a records file's identity, writing to `out` (its suite's world named
    as episodes.recorded_suite does)."""
    settings = identity["settings"]
    return config_from_json(EvalConfig, {**settings, "suite": recorded_suite(settings.get("suite", {})), "out": out}, where)


def episodes_of(identity: Mapping[str, Any], where: str) -> list[EpisodeSpec]:
    try:
        return [EpisodeSpec.from_json(e) for e in identity["episodes"]]
    except (KeyError, TypeError, ValueError) as e:
        raise RecordsFileError(f"{where}: the episode list of its first line is malformed ({e!r})") from e


def expected_keys(cfg: EvalConfig, episodes: list[EpisodeSpec]) -> set[tuple[str, int]]:
    """(row, episode id) of every run of the suite."""
    return {(job[0], e.episode_id) for job in jobs(cfg) for e in episodes}


def _flat(obj: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(obj, Mapping):
        out: dict[str, Any] = {}
        for k, v in obj.items():
            out.update(_flat(v, f"{prefix}.{k}" if prefix else str(k)))
        return out or {prefix: {}}
    if isinstance(obj, list) and any(isinstance(v, (Mapping, list)) for v in obj):
        out = {f"{prefix}.length": len(obj)}
        for i, v in enumerate(obj):
            out.update(_flat(v, f"{prefix}[{i}]"))
        return out
    return {prefix: obj}


def differences(old: Mapping[str, Any], new: Mapping[str, Any], ignore: tuple[str, ...] = (), limit: int = 8) -> list[str]:
    """'setting: old value -> new value' for each setting of two identities that differs
    (dotted names, e.g. 'settings.suite.max_steps'), those starting with an `ignore`
    prefix left out; at most `limit`, then how many more."""
    a, b = _flat(old), _flat(new)
    keys = [k for k in dict.fromkeys([*a, *b]) if not any(k == p or k.startswith(p + ".") or k.startswith(p + "[") for p in ignore)]
    out = [f"{k}: {a.get(k, '(absent)')!r:.60} -> {b.get(k, '(absent)')!r:.60}" for k in keys if a.get(k, ...) != b.get(k, ...)]
    return out[:limit] + ([f"... and {len(out) - limit} more"] if len(out) > limit else [])


# the navigator settings that only rows with a distance source read (Navigator._predict,
# runner._model): the Ours-* rows, the Oracle, SSCExp and the ablation rows
DISTANCE_SETTINGS = ("predict_every_steps", "bin_value", "value_smoothing_m", "keep_predictions")


def reads_distance(method: str) -> bool:
    """Whether a method of --methods navigates on a distance source: its strategy chooses
    goals on distances (PP, CF, DEF, the Oracle's CF; SSCExp is CF on the completion's)."""
    return METHODS.get(method) in DISTANCE_STRATEGIES


def run_reads_distance(identity: Mapping[str, Any]) -> bool:
    """Whether any row of a run (its methods, or an ablation export) reads a distance."""
    s = identity.get("settings", {})
    return bool(s.get("ablation")) or any(reads_distance(str(m)) for m in s.get("methods", ()))


def comparable(identity: Mapping[str, Any], for_merge: bool = False) -> dict:
    """An identity as two runs are compared: the export's path only where an Ours-* row
    uses it; the settings of DISTANCE_SETTINGS only where a row reads a distance; for a
    merge, without the house range, the episode list and the figures (which do not change
    results), the exports by content (not path) and with the rows' labels."""
    full = identity.get("settings", {})
    ours = any(str(m).startswith("Ours") for m in full.get("methods", ()))
    s = {k: v for k, v in full.items() if ours or k != "export"}
    nav = s.get("navigator")
    if isinstance(nav, Mapping):
        # settings added later compare as before they existed where they change nothing:
        # SemExp's goal interval (issue 23) without SemExp rows, far_min_prob or far_value_m unset, no
        # fallback hold, predictions not kept
        drop = {"semexp_every_steps"} if "SemExp" not in full.get("methods", ()) else set()
        # a run whose rows read no distance (RandomExp, FrontierExp, SemExp) gives the same
        # records at any prediction interval, distance-from-bins rule, value smoothing or kept
        # predictions
        if not run_reads_distance(identity):
            drop |= set(DISTANCE_SETTINGS)
        drop |= {"far_min_prob"} if nav.get("far_min_prob") is None else set()
        drop |= {"far_value_m"} if nav.get("far_value_m") is None else set()
        drop |= {"fallback_hold_steps"} if not nav.get("fallback_hold_steps") else set()
        drop |= {"keep_predictions"} if not nav.get("keep_predictions") else set()
        s["navigator"] = {k: v for k, v in nav.items() if k not in drop}
    out = {**identity, "settings": s}
    if not for_merge:
        return out
    s["suite"] = {k: v for k, v in s.get("suite", {}).items() if k not in ("first_house", "num_houses")}
    for k in ("figures", "figure_episodes", "figure_methods", "export", "ablation"):
        s.pop(k, None)
    for k in ("house_ranges", "episodes", "merged_from"):
        out.pop(k, None)
    ex = identity.get("exports", {})
    out["exports"] = {"export": ex.get(full.get("export")) if ours else None, "ablation": [ex.get(f) for f in full.get("ablation", ())]}
    try:
        out["rows"] = [j[0] for j in jobs(eval_config(identity, "", "identity"))]
    except (ValueError, KeyError):
        out["rows"] = None
    return out


# ------------------------------------------------------------------------- lines

def encode_result(r: EpisodeResult) -> str:
    return dumps({"kind": "episode", "record": r.record, "confusion_key": r.confusion_key,
                  "confusion": r.confusion, "timing_ms": r.timing_ms})


def decode_result(d: Mapping[str, Any], where: str) -> EpisodeResult:
    try:
        rec = dict(d["record"])
        for key in ("method", "episode_id", "goal", "success", "spl", "steps"):
            if key not in rec:
                raise KeyError(key)
        conf = None if d.get("confusion") is None else np.asarray(d["confusion"], dtype=np.int64)
        if conf is not None and (conf.ndim != 2 or conf.shape[0] != conf.shape[1]):
            raise ValueError(f"confusion of shape {conf.shape}")
        timing = {str(k): float(v) for k, v in (d.get("timing_ms") or {}).items()}
        if rec.get("semantics") == "gt" and str(rec["method"]).endswith("-GT"):
            rec["method"] = f"{rec['method']}sensor"  # runs before issue 22 named the GT-sensor rows "-GT"
        return EpisodeResult(rec, d.get("confusion_key"), conf, timing)
    except (KeyError, TypeError, ValueError) as e:
        raise RecordsFileError(f"{where}: not an episode run ({e!r})") from e


@dataclass
class RecordsLog:
    """What a records file holds: its identity, its episode runs, its sessions; and how
    many bytes of it are whole lines (`good_bytes`; a torn last line lies beyond)."""

    path: Path
    identity: dict
    results: list[EpisodeResult] = field(default_factory=list)
    sessions: list[dict] = field(default_factory=list)
    good_bytes: int = 0
    torn_bytes: int = 0

    @property
    def keys(self) -> set[tuple[str, int]]:
        return {r.key for r in self.results}


def read_records(path: Path, quiet: bool = False) -> RecordsLog:
    """Parse a records file. A last line without its newline (a kill while writing it) is
    dropped, with a message on stderr unless `quiet`; anything else malformed is a
    RecordsFileError."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise RecordsFileError(f"{path}: cannot read the records file ({e})") from e
    end = data.rfind(b"\n") + 1
    torn = len(data) - end
    lines = data[:end].split(b"\n")[:-1]
    if not lines:
        raise RecordsFileError(f"{path}: empty, no first line with the run's identity")
    parsed = []
    for i, raw in enumerate(lines, 1):
        try:
            d = json.loads(raw)
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise RecordsFileError(f"{path}, line {i}: not JSON ({e}): {raw[:80]!r}") from e
        if not isinstance(d, dict) or d.get("kind") not in ("run", "episode", "session"):
            raise RecordsFileError(f"{path}, line {i}: not a record of a run (kind {d.get('kind') if isinstance(d, dict) else d!r})")
        parsed.append(d)
    head = parsed[0]
    if head["kind"] != "run" or head.get("format") != FORMAT or head.get("version") != VERSION or not isinstance(head.get("identity"), dict):
        raise RecordsFileError(f"{path}, line 1: not the identity of a {FORMAT} v{VERSION} run: {lines[0][:80]!r}")
    log = RecordsLog(path, head["identity"], good_bytes=end, torn_bytes=torn)
    seen: dict[tuple[str, int], int] = {}
    for i, d in enumerate(parsed[1:], 2):
        if d["kind"] == "run":
            raise RecordsFileError(f"{path}, line {i}: a second identity line")
        if d["kind"] == "session":
            log.sessions.append(d)
            continue
        r = decode_result(d, f"{path}, line {i}")
        if r.key in seen:
            raise RecordsFileError(f"{path}, line {i}: {r.key[0]} on episode {r.key[1]} again (first on line {seen[r.key]})")
        seen[r.key] = i
        log.results.append(r)
    if torn and not quiet:
        print(f"[records] {path}: a torn last line ({torn} bytes, written when its run was killed) is left out", file=sys.stderr)
    return log


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_atomic(path: Path, text: str) -> None:
    """Write `text` to `path` through a temporary file and a rename: whole or absent."""
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


class RecordsWriter:
    """Appends lines to a records file, each flushed and fsync'd at once (one writer: the
    evaluator's process, which holds the run folder's lock)."""

    def __init__(self, path: Path, identity: dict | None = None, log: RecordsLog | None = None):
        """A new file with `identity` as its first line, or the file of `log` with its torn
        tail cut off, opened for appending."""
        self.path = Path(path)
        if log is None:
            if identity is None:
                raise ValueError("RecordsWriter needs the identity of a new records file or the log of an existing one")
            write_atomic(self.path, dumps({"kind": "run", "format": FORMAT, "version": VERSION, "identity": identity}) + "\n")
        elif log.torn_bytes:
            os.truncate(self.path, log.good_bytes)
        self._f = open(self.path, "ab")

    def _line(self, text: str) -> None:
        self._f.write(text.encode("utf-8") + b"\n")
        self._f.flush()
        os.fsync(self._f.fileno())

    def append(self, result: EpisodeResult) -> None:
        self._line(encode_result(result))

    def session(self, runs: int, wall_s: float, workers: int, backend: str) -> dict:
        """Append a session's line (session_line); the line."""
        line = session_line(runs, wall_s, workers, backend)
        self._line(dumps(line))
        return line

    def close(self) -> None:
        self._f.close()


def session_line(runs: int, wall_s: float, workers: int, backend: str) -> dict:
    """A session's line. Local sessions also say whether the networks ran in bf16 on this CPU
    (model/precision.py: only where it has bf16 kernels), so runs of two machines can be told
    apart; Ray workers decide on their own machines, and their sessions leave it out."""
    line = {"kind": "session", "runs": runs, "wall_s": round(wall_s, 3), "workers": workers, "backend": backend}
    if backend == "local":
        from model.precision import cpu_bf16_is_native

        line["network_bf16"] = cpu_bf16_is_native()
    return line


def write_records(path: Path, identity: dict, results: list[EpisodeResult], sessions: list[dict]) -> None:
    """A whole records file at once, atomically (a merge's)."""
    lines = [dumps({"kind": "run", "format": FORMAT, "version": VERSION, "identity": identity})]
    lines += [encode_result(r) for r in results] + [dumps(x) for x in sessions]
    write_atomic(Path(path), "\n".join(lines) + "\n")
