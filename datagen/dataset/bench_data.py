"""Data-generation benchmark (`distnav bench data`): render and mapping cost per frame,
end-to-end samples per second per core, bytes per sample on disk, 1 -> 2 worker scaling,
and the cost of the store's integrity step.

    distnav bench data [--shards 4] [--world small] [--episodes-per-shard 2] [--out data/bench/data]    # = python -m datagen.dataset.bench_data

End to end means everything a shard does: house generation, ground truth, simulation,
mapping, exploration policy and planner, packing, compression and the Zarr write. The
house and its ground truth, a shard's fixed cost, are also timed alone, per shard and per
sample (`house_ms_per_sample`, `gt_ms_per_sample`): what a larger world's houses add.

The integrity step (datagen/dataset/integrity.py) is what a shard's write adds so that it
can be checked: the GT read back and compared, every object of the shard read for its size
and CRC-32, the manifest written and read back, the objects checked against it; and, once
per run, the size check of every complete shard (when a run starts and in its summary).
Each shard of one worker is written both with it and without it (the writes of format
version 1), in alternating order; `integrity_overhead_fraction` is the extra time over the
shard's time without it (generation and write), in CPU seconds of the process.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import numpy as np

from datagen.dataset.generate import DataGenConfig, generate_shard, ground_truth, load_house, prepare_store, run
from datagen.dataset.integrity import check_store
from datagen.dataset.store import SAMPLE_ARRAYS, open_store, write_house_gt, write_shard
from datagen.explore.mapper import MapperConfig, SemanticMapper
from datagen.stage_cli import save_results, stage_parser
from datagen.world.camera import Pose
from datagen.world.houses import generate_house_with_topdown
from datagen.world.simulator import TURN_LEFT, SimConfig, Simulator
from datagen.world.worlds import DEFAULT_WORLD, WORLDS, global_map_cells, world_config


def frame_costs(frames: int = 200, world: str = DEFAULT_WORLD) -> dict[str, float]:
    scene, td = generate_house_with_topdown(0, world_config(world))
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
    mapper = SemanticMapper(MapperConfig(global_size_cells=global_map_cells(world)))
    mapper.reset(pose)
    t0 = time.perf_counter()
    for o in obs:
        mapper.update(o.depth_m, o.semantic, o.pose)
    out["mapping_ms_per_frame"] = 1000 * (time.perf_counter() - t0) / frames
    return out


def fixed_costs(cfg: DataGenConfig, shards: int) -> dict[str, float]:
    """What a shard costs before its episodes, per shard and per sample: the house (plan,
    furniture, mesh, checks) and its ground truth (an FMM field per target over the whole
    house), in CPU seconds of this process, over `shards` houses."""
    house = gt = 0.0
    for s in range(shards):
        t0 = time.process_time()
        _seed, scene, td = load_house(cfg, s)
        t1 = time.process_time()
        ground_truth(cfg, scene, td, MapperConfig())
        house, gt = house + t1 - t0, gt + time.process_time() - t1
    per = 1000 / shards
    return {"house_ms_per_shard": house * per, "gt_ms_per_shard": gt * per,
            "house_ms_per_sample": house * per / cfg.samples_per_shard, "gt_ms_per_sample": gt * per / cfg.samples_per_shard}


def end_to_end(cfg: DataGenConfig, workers: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.zarr"
        s = run(out, cfg, workers=workers, progress=False)
    return s


def _plain_write(root, res) -> None:
    """A shard's write without the integrity step (the procedure of format version 1): the
    GT created over any old one, the arrays, the flag."""
    arr = root["gt"].create_array(str(res.house_seed), shape=res.gt.shape, chunks=res.gt.shape, dtype="float16",
                                  compressors=root["maps"].compressors, fill_value=np.inf, overwrite=True)
    arr[...] = res.gt.astype(np.float16)
    arr.attrs.update({"origin_xy_m": [float(v) for v in res.gt_origin_xy_m], "cell_size_m": float(res.cell_size_m)})
    s = int(root.attrs["samples_per_shard"])
    for name in SAMPLE_ARRAYS:
        root[name][res.shard * s : (res.shard + 1) * s] = res.samples[name]
    root["complete"][res.shard] = True


def integrity_cost(cfg: DataGenConfig, shards: int) -> dict[str, float]:
    """Per shard of one worker: generation, then the shard written twice, into one store
    with the integrity step (write_house_gt + write_shard) and into another without it
    (`_plain_write`), in alternating order; plus the store check a run makes at its start
    and in its summary. The overhead is (with - without) / (generation + without), in CPU
    seconds of this process (what other processes on a shared machine do does not count)."""
    gen = with_ = without = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        checked, plain = Path(tmp) / "with.zarr", Path(tmp) / "without.zarr"
        prepare_store(checked, cfg)
        prepare_store(plain, cfg)
        roots = open_store(checked, mode="r+"), open_store(plain, mode="r+")
        for s in range(shards):
            t0 = time.process_time()
            res = generate_shard(cfg, s)
            gen += time.process_time() - t0
            for which in ((0, 1) if s % 2 == 0 else (1, 0)):
                t0 = time.process_time()
                if which == 0:
                    write_house_gt(roots[0], res.house_seed, res.gt, res.gt_origin_xy_m, res.cell_size_m)
                    write_shard(roots[0], s, res.samples)
                    with_ += time.process_time() - t0
                else:
                    _plain_write(roots[1], res)
                    without += time.process_time() - t0
        t0 = time.process_time()
        assert check_store(roots[0]).intact == list(range(shards))
        check_s = time.process_time() - t0
    base = gen + without
    return {
        "shard_cpu_s_generation": gen / shards,
        "shard_write_cpu_s_with_integrity": with_ / shards,
        "shard_write_cpu_s_without_integrity": without / shards,
        "integrity_store_check_cpu_s": check_s,
        "integrity_overhead_fraction": (with_ - without + 2 * check_s) / base,
    }


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = stage_parser(__doc__, prog)
    ap.add_argument("--shards", type=int, default=4, help="houses (shards of the default config) generated end to end, per worker count")
    ap.add_argument("--world", type=str, default=DEFAULT_WORLD, choices=list(WORLDS), help="the named world of the houses")
    ap.add_argument("--episodes-per-shard", type=int, default=DataGenConfig.episodes_per_shard, help="episodes per house (the store's)")
    ap.add_argument("--out", type=str, default="data/bench/data", help="folder of results.json and config.yaml")
    args = ap.parse_args(argv)
    res = frame_costs(world=args.world)
    cfg = DataGenConfig(world=args.world, num_shards=args.shards, episodes_per_shard=args.episodes_per_shard)
    res.update(fixed_costs(cfg, args.shards))
    one = end_to_end(cfg, 1)
    two = end_to_end(cfg, 2)
    res.update(integrity_cost(cfg, args.shards))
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
