"""The summary `distnav data` prints of a store: its shards, samples, houses and size,
and the rate of the run that made it.
"""

from __future__ import annotations

from pathlib import Path

from datagen.dataset.store import complete_shards, open_store


def store_bytes(path: Path) -> int:
    return sum(f.stat().st_size for f in Path(path).rglob("*") if f.is_file())


def summarize(out: Path, seconds: float, shards_done: int, steps: int) -> dict:
    root = open_store(out)
    done = complete_shards(root)
    s = int(root.attrs["samples_per_shard"])
    n = len(done) * s
    size = store_bytes(out)
    return {
        "store": str(out),
        "complete_shards": int(len(done)),
        "num_shards": int(root.attrs["num_shards"]),
        "samples": int(n),
        "houses": int(len(root["gt"])),
        "bytes": int(size),
        "bytes_per_sample": float(size / max(n, 1)),
        "seconds": float(seconds),
        "shards_this_run": int(shards_done),
        "samples_per_s": float(shards_done * s / seconds) if seconds > 0 else 0.0,
        "steps_per_s": float(steps / seconds) if seconds > 0 else 0.0,
    }
