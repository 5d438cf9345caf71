"""The training step with the 1 x 1 head on the whole map (base) and on B_exp's cells (cells), fp32
channels_last, width 16, nearest, alternating runs (reports/2026-12-18-cpu-precision.md section 2)."""

import time

import torch

from datagen.spec import SPEC
from model.losses import MaskedCells, bin_weights, bins_from_distance, weighted_ce, weighted_ce_loss
from model.network import DistanceUNet, UNetConfig
from model.train.bench_train import B_EXP_FRACTION, ring_masks

torch.set_num_threads(2)


def run(mode: str, steps: int = 4, batch: int = 8) -> tuple[float, float]:
    torch.manual_seed(0)
    net = DistanceUNet(UNetConfig(width=16, upsample="nearest")).to(memory_format=torch.channels_last)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    g = torch.Generator().manual_seed(0)
    x = (torch.rand(batch, 17, 240, 240, generator=g) < 0.1).float().contiguous(memory_format=torch.channels_last)
    dist = torch.rand(batch, 6, 240, 240, generator=g) * 12
    mask = ring_masks(batch, 240, B_EXP_FRACTION, g)
    w = bin_weights(5, "cpu")
    times = []
    for i in range(steps + 1):
        t0 = time.perf_counter()
        if mode == "base":
            loss = weighted_ce_loss(net.split_targets(net(x)), bins_from_distance(dist, SPEC.default_partition_m), mask, w)
        else:
            cells = MaskedCells(mask)
            true = bins_from_distance(cells.take(dist), SPEC.default_partition_m)
            loss = cells.mean(weighted_ce(net.head_at(cells.take(net.features(x))), true, w))
        opt.zero_grad()
        loss.backward()
        opt.step()
        if i:
            times.append(time.perf_counter() - t0)
    return batch / (sum(times) / len(times)), float(loss.detach())


best: dict[str, float] = {}
for _ in range(2):
    for mode in ("base", "cells"):
        rate, loss = run(mode)
        best[mode] = max(best.get(mode, 0.0), rate)
        print(mode, round(rate, 2), loss, flush=True)
print(best, best["cells"] / best["base"])
