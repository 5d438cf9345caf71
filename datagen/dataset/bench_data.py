"""Data-generation benchmark (`distnav bench data`): render and mapping cost per frame,
end-to-end samples per second per core, bytes per sample on disk, 1 -> 2 worker scaling.

    distnav bench data [--shards 4] [--out data/bench/data]    # = python -m datagen.dataset.bench_data

End to end means everything a shard does: house generation, ground truth, simulation,
mapping, exploration policy and planner, packing, compression and the Zarr write.
"""

from __future__ import annotations

import dataclasses
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from datagen.dataset.generate import DataGenConfig, run
from datagen.explore.mapper import SemanticMapper
from datagen.stage_cli import save_results, stage_parser
from datagen.world.camera import Pose
from datagen.world.houses import generate_house_with_topdown
from datagen.world.simulator import TURN_LEFT, SimConfig, Simulator


def frame_costs(frames: int = 200) -> dict[str, float]:
    scene, td = generate_house_with_topdown(0)
    free = np.argwhere(td.traversable)
    r, c = free[len(free) // 2]
    x, y = td.grid.cell_center_m(r, c)
    pose = Pose(float(x), float(y), 0.0)
    out = {}
    for mode in ("gt", "detector"):
        sim = Simulator(scene, td, SimConfig(semantic_mode=mode), rng=np.random.default_rng(0))
        sim.reset(pose)
        t0 = time.perf_counter()
        obs = [sim.step(TURN_LEFT) for _ in range(frames)]
        out[f"render_ms_per_frame_160x120_{mode}"] = 1000 * (time.perf_counter() - t0) / frames
    mapper = SemanticMapper()
    mapper.reset(pose)
    t0 = time.perf_counter()
    for o in obs:
        mapper.update(o.depth_m, o.semantic, o.pose)
    out["mapping_ms_per_frame"] = 1000 * (time.perf_counter() - t0) / frames
    return out


def end_to_end(cfg: DataGenConfig, workers: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.zarr"
        s = run(out, cfg, workers=workers, progress=False)
    return s


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = stage_parser(__doc__, prog)
    ap.add_argument("--shards", type=int, default=4, help="houses (shards of the default config) generated end to end, per worker count")
    ap.add_argument("--out", type=str, default="data/bench/data", help="folder of results.json and config.yaml")
    args = ap.parse_args(argv)
    res = frame_costs()
    cfg = dataclasses.replace(DataGenConfig(), num_shards=args.shards)
    one = end_to_end(cfg, 1)
    two = end_to_end(cfg, 2)
    res.update({
        "sample_every_steps": cfg.sample_every_steps,
        "samples_per_shard": cfg.samples_per_shard,
        "samples_per_s_1_worker": one["samples_per_s"],
        "steps_per_s_1_worker": one["steps_per_s"],
        "samples_per_s_2_workers": two["samples_per_s"],
        "scaling_1_to_2_workers": two["samples_per_s"] / one["samples_per_s"],
        "bytes_per_sample_on_disk": one["bytes_per_sample"],
    })
    print(json.dumps(res, indent=2))
    save_results(ap, args, args.out, res)


if __name__ == "__main__":
    main()
