"""Training benchmark (`distnav bench train`): samples/s per precision and memory layout, the
data pipeline alone, inference latency and peak memory, on this machine's CPU (and GPU
when there is one); the plain UNet and, for width 16, the one with context blocks.

    distnav bench train [--store data/datasets/default] [--steps 6] [--batch 8] [--compile]    # = python -m model.train.bench_train

Every setting trains with the training module's loss, on B_exp's cells alone, with masks of
B_exp's share in real data (B_EXP_FRACTION). The trained loop is channels_last in the
precision the trainer takes here (`trained_precision`: bf16 on a GPU or a CPU with bf16
kernels, else fp32: model/precision.py; on such a CPU the bf16 grid is skipped and bf16 is
timed once, over 2 steps). The naive loop (fp32, NCHW, the cross-entropy of every cell then
masked) and the trained loop with that whole-map loss are timed too, and the ratio
`w16_trained_over_fp32_nchw` is the best of `--repeats` alternating runs of each against the
naive loop.

`--compile` adds the trained loop at width 16 with torch.compile (the training module's
`compile` option) and its compile seconds, also as a ratio to the naive loop.

The data-pipeline figure is measured with and without the store's integrity checks of each
shard read (presence and size of its objects against its manifest, its house checked
against the manifest, its house's GT CRC-32 on load: datagen/dataset/integrity.py), best of
`--repeats` alternating runs each; `data_pipeline_integrity_overhead_fraction` is the
checks timed on their own over a shard's read without them, in CPU seconds of the process
(the pipeline rates are wall-clock, noisy on a shared machine). The check of every shard before training (`list_shards`) is timed
on its own.
"""

from __future__ import annotations

import json
import resource
import time
from pathlib import Path

import torch

from datagen.spec import SPEC
from datagen.stage_cli import save_results, stage_parser
from model.losses import MaskedCells, bin_weights, bins_from_distance, masked_mean, weighted_ce, weighted_ce_loss
from model.network import DistanceUNet, UNetConfig
from model.precision import cpu_bf16_is_native

CONTEXT = (2, 4, 8)  # model/configs/context.yaml
# B_exp's share of a sample's cells: 0.285 in the mp3d world's data (300 samples of train
# houses 0-5, `distnav inspect`); the benchmark's masks are rings of that share.
B_EXP_FRACTION = 0.285


def ring_masks(batch: int, size: int, fraction: float, generator: torch.Generator) -> torch.Tensor:
    """(batch, size, size) bool: per sample a ring around a random centre covering about
    `fraction` of the cells (the frontier's band around an explored region)."""
    yy, xx = torch.meshgrid(torch.arange(size, dtype=torch.float32), torch.arange(size, dtype=torch.float32), indexing="ij")
    out = torch.zeros(batch, size, size, dtype=torch.bool)
    radius = 0.3 * size
    half = fraction * size * size / (4 * torch.pi * radius)
    for b in range(batch):
        cy, cx = (0.35 + 0.3 * torch.rand(2, generator=generator)) * size
        out[b] = ((torch.hypot(yy - cy, xx - cx) - radius).abs() < half)
    return out


def train_speed(device: str, precision: str, channels_last: bool, width: int, batch: int, steps: int,
                context: tuple[int, ...] = (), compiled: bool = False, timings: dict | None = None,
                whole_map_loss: bool = False, upsample: str = "bilinear") -> float:
    """Samples/s of `steps` Adam steps after a first one (the warm-up; with `compiled`, the
    network's forward and backward compiled by torch.compile's inductor, as the training
    module's `compile` option does: the first step's seconds, the compilation, go to
    timings["first_step_s"]). The loss is the training module's, on B_exp's cells alone
    (model.losses.MaskedCells, the head run on those cells only: DistanceUNet.head_at), or
    with `whole_map_loss` the naive form: the cross-entropy of every cell, then the masked
    mean."""
    torch.manual_seed(0)
    net = DistanceUNet(UNetConfig(width=width, context_dilations=context, upsample=upsample)).to(device)
    fmt = torch.channels_last if channels_last else torch.contiguous_format
    net = net.to(memory_format=fmt)
    if compiled:
        net.compile()
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    g = torch.Generator().manual_seed(0)
    x = (torch.rand(batch, 17, 240, 240, generator=g) < 0.1).float().to(device).contiguous(memory_format=fmt)
    dist = (torch.rand(batch, 6, 240, 240, generator=g) * 12).to(device)
    mask = ring_masks(batch, 240, B_EXP_FRACTION, g).to(device)
    bins = bins_from_distance(dist, SPEC.default_partition_m)
    w = bin_weights(5, device)
    dtype = {"fp32": None, "bf16": torch.bfloat16, "fp16": torch.float16}[precision]
    times = []
    for i in range(steps + 1):
        if device == "cuda":
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        with torch.autocast(device_type=device, dtype=dtype, enabled=dtype is not None):
            if whole_map_loss:
                loss = masked_mean(weighted_ce(net.split_targets(net(x)), bins, w), mask)
            elif compiled:  # the compiled network keeps its whole-map forward (as the module)
                loss = weighted_ce_loss(net.split_targets(net(x)), bins, mask, w)
            else:  # the training module's step: the head on B_exp's cells only
                cells = MaskedCells(mask)
                loss = cells.mean(weighted_ce(net.head_at(cells.take(net.features(x))), cells.take(bins), w))
        opt.zero_grad()
        loss.backward()
        opt.step()
        if device == "cuda":
            torch.cuda.synchronize()
        if i:  # the first step warms up
            times.append(time.perf_counter() - t0)
        elif timings is not None:
            timings["first_step_s"] = time.perf_counter() - t0
    return batch / (sum(times) / len(times))


def infer_ms(device: str, width: int, precision: str, context: tuple[int, ...] = (), repeats: int = 10) -> float:
    net = DistanceUNet(UNetConfig(width=width, context_dilations=context)).to(device).eval().to(memory_format=torch.channels_last)
    x = torch.zeros(1, 17, 240, 240, device=device).contiguous(memory_format=torch.channels_last)
    dtype = torch.bfloat16 if precision == "bf16" else None
    with torch.inference_mode(), torch.autocast(device_type=device, dtype=dtype, enabled=dtype is not None):
        for _ in range(min(3, repeats)):
            net(x)
        t0 = time.perf_counter()
        for _ in range(repeats):
            net(x)
        if device == "cuda":
            torch.cuda.synchronize()
    return 1000 * (time.perf_counter() - t0) / repeats


def pipeline_speed(store: Path, samples: int = 200, check_integrity: bool = True) -> float:
    from model.train.dataset import ShardSamples, list_shards

    keys, _ = list_shards([str(store)])
    ds = ShardSamples([str(store)], keys, shuffle=True, augment=True, check_integrity=check_integrity)
    t0 = time.perf_counter()
    n = 0
    for _ in ds:
        n += 1
        if n >= samples:
            break
    return n / (time.perf_counter() - t0)


def pipeline_integrity(store: Path, repeats: int = 3, samples: int = 200) -> dict[str, float]:
    """The integrity checks' cost in the data pipeline: its samples/s with and without them
    (best of `repeats` alternating runs; noisy on a shared machine), and, timed on their own,
    the checks of each shard read (a fresh index per pass: the manifest read, the objects'
    sizes, the house's GT CRC-32) against the read of a shard without them (its GT loaded);
    and the seconds of the check of every shard before training (`list_shards`)."""
    from datagen.dataset.integrity import ShardIndex
    from datagen.dataset.store import open_store
    from model.train.dataset import ShardSamples, list_shards

    best = {True: 0.0, False: 0.0}
    for _ in range(max(1, repeats)):
        for check in (True, False):
            best[check] = max(best[check], pipeline_speed(store, samples, check))
    t0 = time.perf_counter()
    keys, _ = list_shards([str(store)])
    listing_s = time.perf_counter() - t0
    root, check_s, read_s = open_store(store), [], []
    for _ in range(max(1, repeats)):  # CPU seconds of this process: what other processes do does not count
        idx, t0 = ShardIndex(root, str(store)), time.process_time()
        for _, sh in keys:
            man = idx.require_intact(sh)
            assert not idx.gt_problems(man.house, sh)
        check_s.append((time.process_time() - t0) / len(keys))
        ds, t0 = ShardSamples([str(store)], keys, shuffle=False, check_integrity=False), time.process_time()
        for key in keys:
            ds.read_shard(key)
        read_s.append((time.process_time() - t0) / len(keys))
    return {
        "data_pipeline_samples_per_s_1_process": round(best[True], 1),
        "data_pipeline_samples_per_s_without_integrity_checks": round(best[False], 1),
        "integrity_check_cpu_ms_per_shard_read": round(1000 * min(check_s), 3),
        "shard_read_cpu_ms_without_integrity_checks": round(1000 * min(read_s), 1),
        "data_pipeline_integrity_overhead_fraction": round(min(check_s) / min(read_s), 5),
        "integrity_list_shards_s": round(listing_s, 4),
        "integrity_list_shards_count": len(keys),
    }


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = stage_parser(__doc__, prog)
    ap.add_argument("--store", type=str, default="data/datasets/default", help="a store for the data-pipeline figure (skipped if absent)")
    ap.add_argument("--steps", type=int, default=6, help="timed optimizer steps per setting (after one warm-up step)")
    ap.add_argument("--batch", type=int, default=8, help="samples per step")
    ap.add_argument("--repeats", type=int, default=3,
                    help="alternating runs: the naive and the trained loop (the ratio), and the data pipeline with and without the integrity checks")
    ap.add_argument("--compile", action="store_true",
                    help="also width 16, bf16, channels_last with torch.compile (inductor; 45-70 s to compile on 2 cores, cold)")
    ap.add_argument("--out", type=str, default="data/bench/train", help="folder of results.json and config.yaml")
    args = ap.parse_args(argv)
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    res: dict = {"threads": torch.get_num_threads(), "cpu_bf16_native": cpu_bf16_is_native()}
    for dev in devices:
        # bf16 where the trainer uses it: a GPU, or a CPU with bf16 kernels (model/precision.py);
        # elsewhere the trainer runs fp32 (model/train/cpu_precision.py) and bf16 is timed once
        native = dev == "cuda" or cpu_bf16_is_native()
        tp = "bf16" if native else "fp32"
        res[f"{dev}_trained_precision"] = tp
        for width in (16, 32):
            for prec in ("fp32", "bf16") if native else ("fp32",):
                for cl in (False, True):
                    key = f"{dev}_w{width}_{prec}_{'channels_last' if cl else 'nchw'}_samples_per_s"
                    res[key] = round(train_speed(dev, prec, cl, width, args.batch, args.steps), 2)
        if not native:  # what bf16 would cost here: 2 steps are enough at 8x slower
            res[f"{dev}_w16_bf16_channels_last_samples_per_s"] = round(train_speed(dev, "bf16", True, 16, args.batch, 2), 2)
        # The ratio: the naive loop (fp32, NCHW, the cross-entropy of every cell then masked)
        # against the training module's (channels_last, the loss on B_exp's cells, in the
        # trained precision), and the same with the whole-map loss, timed alternately
        # `--repeats` times, best of each (single runs of a few steps vary by 10-40 % in one process)
        best = {"naive": 0.0, "trained": 0.0, "whole": 0.0, "nearest": 0.0, "naive_nearest": 0.0}
        for _ in range(max(1, args.repeats)):
            for name, (prec, cl, whole, up) in (("naive", ("fp32", False, True, "bilinear")), ("trained", (tp, True, False, "bilinear")),
                                                ("whole", (tp, True, True, "bilinear")), ("nearest", (tp, True, False, "nearest")),
                                                ("naive_nearest", ("fp32", False, True, "nearest"))):
                best[name] = max(best[name], train_speed(dev, prec, cl, 16, args.batch, args.steps, whole_map_loss=whole, upsample=up))
        naive = res[f"{dev}_w16_fp32_nchw_whole_map_loss_samples_per_s"] = round(best["naive"], 2)
        res[f"{dev}_w16_trained_best_samples_per_s"] = round(best["trained"], 2)
        res[f"{dev}_w16_trained_whole_map_loss_samples_per_s"] = round(best["whole"], 2)
        res[f"{dev}_w16_trained_over_fp32_nchw"] = round(best["trained"] / naive, 2)
        # the same with nearest upsampling (UNetConfig.upsample), against its own naive loop
        res[f"{dev}_w16_nearest_trained_samples_per_s"] = round(best["nearest"], 2)
        res[f"{dev}_w16_nearest_fp32_nchw_whole_map_loss_samples_per_s"] = round(best["naive_nearest"], 2)
        res[f"{dev}_w16_nearest_trained_over_fp32_nchw"] = round(best["nearest"] / best["naive_nearest"], 2)
        if args.compile:
            first: dict = {}
            res[f"{dev}_w16_trained_compiled_samples_per_s"] = rate = round(
                train_speed(dev, tp, True, 16, args.batch, args.steps, compiled=True, timings=first), 2)
            res[f"{dev}_w16_trained_compiled_over_fp32_nchw"] = round(rate / naive, 2)
            res[f"{dev}_w16_trained_compile_s"] = round(first["first_step_s"], 1)
        res[f"{dev}_w16_context_trained_samples_per_s"] = round(
            train_speed(dev, tp, True, 16, args.batch, args.steps, CONTEXT), 2)
        for ctx in ((), CONTEXT):
            tag = "_context" if ctx else ""
            res[f"{dev}_w16{tag}_infer_ms_fp32"] = round(infer_ms(dev, 16, "fp32", ctx), 1)
            res[f"{dev}_w16{tag}_infer_ms_bf16"] = round(infer_ms(dev, 16, "bf16", ctx, repeats=10 if native else 2), 1)
    if Path(args.store).exists():
        res.update(pipeline_integrity(Path(args.store), args.repeats))
    res["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    print(json.dumps(res, indent=2))
    save_results(ap, args, args.out, res)


if __name__ == "__main__":
    main()
