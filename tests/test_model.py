"""The distance model without training: network shapes, labels and losses, metrics, the
export format and its loader, and the shard-aware dataset and data module."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torch.utils.data import DataLoader

import model.train.dataset as dataset_mod
from datagen.dataset.store import HouseGTCache, StoreLayout, create_store, open_store, unpack_maps
from datagen.explore.frontier import near_frontier_mask
from datagen.world.bins import DEFAULT_PARTITION_M, PAPER_PARTITIONS_M, class_weights, distance_to_bins
from datagen.world.categories import MAP_CHANNELS, TARGET_CATEGORIES
from model.export import EXPORT_VERSION, ExportConfig, load_export, save_export
from model.losses import (
    MaskedCells,
    bin_weights,
    bins_from_distance,
    confusion,
    confusion_metrics,
    huber_error,
    masked_mean,
    regression_loss,
    weighted_ce,
    weighted_ce_loss,
)
from model.network import DistanceUNet, ResBlock, UNetConfig
from model.train.datamodule import DistanceDataModule
from model.train.dataset import ShardSamples, list_shards, split_by_house
from model.train.module import init_weights

REPO = Path(__file__).resolve().parents[1]


# --------------------------------------------------------------------------- network


def test_classification_head_has_one_group_of_bins_per_target():
    net = DistanceUNet(UNetConfig(width=4)).eval()
    with torch.no_grad():
        out = net(torch.rand(2, 17, 240, 240))
    assert out.shape == (2, 6 * 5, 240, 240)
    split = net.split_targets(out)
    assert split.shape == (2, 6, 5, 240, 240)
    # target t's bins are channels t*n_b .. t*n_b + n_b - 1
    assert torch.equal(split[:, 3, 2], out[:, 3 * 5 + 2])
    assert torch.equal(split[:, 5, 4], out[:, 29])


@pytest.mark.parametrize("num_bins", [2, 3, 4])
def test_head_follows_the_bin_count(num_bins):
    net = DistanceUNet(UNetConfig(width=4, num_bins=num_bins)).eval()
    with torch.no_grad():
        out = net(torch.rand(1, 17, 32, 32))
    assert out.shape == (1, 6 * num_bins, 32, 32)
    assert net.split_targets(out).shape == (1, 6, num_bins, 32, 32)


def test_regression_head_has_one_channel_per_target():
    net = DistanceUNet(UNetConfig(width=4, num_bins=0)).eval()
    with torch.no_grad():
        out = net(torch.rand(2, 17, 40, 40))
    assert out.shape == (2, 6, 40, 40)
    assert net.split_targets(out) is out


@pytest.mark.parametrize("hw", [(37, 53), (241, 239), (15, 16), (1, 1)])
def test_odd_map_sizes_keep_their_size(hw):
    net = DistanceUNet(UNetConfig(width=4)).eval()
    with torch.no_grad():
        out = net(torch.rand(1, 17, *hw))
    assert out.shape == (1, 30, *hw)


def test_three_downsampling_and_three_upsampling_resblocks_with_skip_concatenation():
    w = 4
    net = DistanceUNet(UNetConfig(width=w)).eval()
    blocks = [(name, m) for name, m in net.named_modules() if isinstance(m, ResBlock)]
    assert len(blocks) == 6
    sizes: list[tuple[str, int, int]] = []
    hooks = [m.register_forward_hook(lambda mod, inp, out, n=name: sizes.append((n, inp[0].shape[1], out.shape[-1])))
             for name, m in blocks]
    with torch.no_grad():
        net(torch.rand(1, 17, 240, 240))
    for h in hooks:
        h.remove()
    # forward order: 3 halvings 240 -> 120 -> 60 -> 30, then 3 doublings back to 240
    assert [s for _, _, s in sizes] == [120, 60, 30, 60, 120, 240]
    downs = [m for _, m in blocks if m.conv1.stride == (2, 2)]
    assert len(downs) == 3
    # every up level reads the upsampled features concatenated with the same-level ones
    in_ch = {n: c for n, c, _ in sizes}
    assert in_ch["up3"] == 8 * w + 4 * w and in_ch["up2"] == 4 * w + 2 * w and in_ch["up1"] == 2 * w + w


@pytest.mark.parametrize("width", [4, 8])
def test_channels_last_backward_with_narrow_widths(width):
    """Regression test: torch 2.13's CPU backward of a strided 1x1 conv in channels_last
    with < 16 input channels corrupts memory (the process aborts); the ResBlock's skip
    avoids that op."""
    net = DistanceUNet(UNetConfig(width=width)).to(memory_format=torch.channels_last)
    x = torch.rand(2, 17, 64, 64).contiguous(memory_format=torch.channels_last)
    for _ in range(3):
        net(x).square().mean().backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in net.parameters())


def test_downsampling_skip_equals_a_strided_1x1_convolution():
    torch.manual_seed(0)
    block = ResBlock(4, 8, stride=2).eval()
    for bn in (block.bn1, block.bn2, block.skip[1]):
        bn.running_mean.uniform_(-1, 1)
        bn.running_var.uniform_(0.5, 2)
    for h in (16, 17):
        x = torch.rand(2, 4, h, h + 2)
        with torch.no_grad():
            y = F.relu(block.bn1(block.conv1(x)))
            y = block.bn2(block.conv2(y))
            ref = F.relu(y + block.skip[1](F.conv2d(x, block.skip[0].weight, stride=2)))
            assert torch.allclose(block(x), ref, atol=1e-6)


def input_extent(net: DistanceUNet, size: int = 240, cell: int | None = None) -> tuple[int, int]:
    """First and last input row whose values change the output at (cell, cell), the
    centre by default (the receptive field), every BatchNorm scale at 1 so that no branch
    is switched off."""
    cell = size // 2 if cell is None else cell
    for m in net.modules():
        if isinstance(m, torch.nn.BatchNorm2d):  # scale 1 and a positive shift: no branch off, no ReLU dead
            torch.nn.init.ones_(m.weight)
            torch.nn.init.constant_(m.bias, 0.5)
    net.eval()
    x = (torch.rand(1, 17, size, size, generator=torch.Generator().manual_seed(0)) < 0.2).float().requires_grad_(True)
    net(x)[0, :, cell, cell].sum().backward()
    rows = (x.grad.abs().sum(dim=(0, 1, 3)) > 0).nonzero().flatten()
    return int(rows.min()), int(rows.max())


def test_context_blocks_widen_the_receptive_field_to_the_whole_map():
    """The plain UNet sees 85 cells (4.2 m) around a cell; with context blocks of dilation
    2, 4, 8 at 1/8 the centre's output depends on the whole 240-cell map."""
    torch.manual_seed(0)
    lo, hi = input_extent(DistanceUNet(UNetConfig(width=4)))
    assert hi - lo + 1 == 85 and lo < 120 < hi  # (74, 158): the strides put it off centre
    assert input_extent(DistanceUNet(UNetConfig(width=4, context_dilations=(2, 4, 8)))) == (0, 239)
    # a corner cell: 150 cells of the map (7.5 m), against 43 without
    assert input_extent(DistanceUNet(UNetConfig(width=4, context_dilations=(2, 4, 8))), cell=0) == (0, 150)


def test_context_blocks_start_as_the_identity_of_the_weights_they_are_added_to(tmp_path):
    plain = random_net(UNetConfig(width=4), seed=1)
    wide = DistanceUNet(UNetConfig(width=4, context_dilations=(2, 4, 8)))
    new, partition = init_weights(wide, export_of(plain, tmp_path / "plain"))
    assert partition == DEFAULT_PARTITION_M
    assert new and all(k.startswith("context.") for k in new)
    assert set(new) == set(wide.state_dict()) - set(plain.state_dict())
    x = torch.rand(2, 17, 64, 64)
    with torch.no_grad():
        assert torch.allclose(wide.eval()(x), plain(x), atol=1e-5)
    # and they train: one step moves the blocks' zero scale
    wide.train()
    opt = torch.optim.SGD(wide.parameters(), lr=0.1)
    wide(x).square().mean().backward()
    opt.step()
    assert wide.context[0].bn2.weight.abs().sum() > 0


def test_init_weights_from_a_checkpoint_and_its_errors(tmp_path):
    plain = random_net(UNetConfig(width=4), seed=2)
    ckpt = tmp_path / "last.ckpt"
    torch.save({"state_dict": {f"net.{k}": v for k, v in plain.state_dict().items()}, "global_step": 5}, ckpt)
    wide = DistanceUNet(UNetConfig(width=4, context_dilations=(3,)))
    init_weights(wide, ckpt)
    assert torch.equal(wide.state_dict()["head.weight"], plain.state_dict()["head.weight"])
    with pytest.raises(ValueError, match=r"last\.ckpt.*another shape"):  # width 8 against 4
        init_weights(DistanceUNet(UNetConfig(width=8)), ckpt)
    with pytest.raises(FileNotFoundError, match="nowhere"):
        init_weights(wide, tmp_path / "nowhere")
    with pytest.raises(FileNotFoundError, match="model.safetensors"):
        init_weights(wide, tmp_path)
    partial = tmp_path / "partial.ckpt"  # a weight outside the context blocks missing
    torch.save({"state_dict": {f"net.{k}": v for k, v in plain.state_dict().items() if k != "head.weight"}}, partial)
    with pytest.raises(ValueError, match=r"partial\.ckpt.*lacks.*head\.weight"):
        init_weights(DistanceUNet(UNetConfig(width=4)), partial)
    (tmp_path / "text.ckpt").write_text("not a checkpoint")
    with pytest.raises(ValueError, match=r"text\.ckpt: not an export folder or a readable checkpoint"):
        init_weights(wide, tmp_path / "text.ckpt")
    bad = tmp_path / "other.ckpt"
    torch.save({"state_dict": {"layer.weight": torch.zeros(1)}}, bad)
    with pytest.raises(ValueError, match="other.ckpt.*no net"):
        init_weights(wide, bad)


def test_a_model_refuses_an_init_from_source_of_another_partition(tmp_path):
    """Same head shape (5 bins), other edges: the weights would load and mean other bins."""
    from model.train.module import DistanceModel

    source = export_of(random_net(UNetConfig(width=4)), tmp_path / "default_bins")
    ok = DistanceModel(width=4, context_dilations=[2], init_from=str(source))
    assert ok.new_weights and all(k.startswith("context.0.") for k in ok.new_weights)
    with pytest.raises(ValueError, match=r"default_bins: trained for the partition \(1\.0, 2\.0, 4\.0, 8\.0, inf\)"):
        DistanceModel(width=4, partition_m=[0.5, 1.0, 2.0, 4.0, math.inf], init_from=str(source))


def test_init_weights_refuses_an_export_of_another_channel_or_target_order(tmp_path):
    """Same shapes, other meaning: an export whose map channels or targets are in another
    order would load without a shape error; init_from names the field instead."""
    net = random_net(UNetConfig(width=4))
    swapped = (MAP_CHANNELS[1], MAP_CHANNELS[0], *MAP_CHANNELS[2:])
    src = save_export(net, tmp_path / "swapped", ExportConfig(network=net.config, partition_m=DEFAULT_PARTITION_M,
                                                               map_channels=swapped))
    with pytest.raises(ValueError, match=r"init_from .*swapped: .*config\.json .*categories\.map_channels: recorded"):
        init_weights(DistanceUNet(UNetConfig(width=4)), src)
    targets = tuple(reversed(TARGET_CATEGORIES))
    src = save_export(net, tmp_path / "targets", ExportConfig(network=net.config, partition_m=DEFAULT_PARTITION_M,
                                                               target_categories=targets))
    with pytest.raises(ValueError, match=r"init_from .*targets: .*config\.json .*categories\.targets: recorded"):
        init_weights(DistanceUNet(UNetConfig(width=4)), src)
    same = export_of(net, tmp_path / "same")  # the default order loads
    init_weights(DistanceUNet(UNetConfig(width=4)), same)


def test_an_export_with_context_blocks_round_trips_and_an_older_config_is_the_plain_unet(tmp_path):
    cfg = UNetConfig(width=4, context_dilations=(2, 4, 8))
    net = random_net(cfg, seed=4)
    folder = save_export(net, tmp_path / "e", ExportConfig(network=cfg, partition_m=DEFAULT_PARTITION_M))
    assert json.loads((folder / "config.json").read_text())["network"]["context_dilations"] == [2, 4, 8]
    loaded, ecfg = load_export(folder)
    assert ecfg.network == cfg
    x = torch.rand(1, 17, 48, 48)
    with torch.no_grad():
        assert torch.equal(net(x), loaded(x))
    # a config.json without the option is the plain UNet: context weights do not fit it
    edit_config(folder, lambda d: d["network"].pop("context_dilations"))
    with pytest.raises(ValueError, match="unexpected.*context"):
        load_export(folder)
    # a plain export writes no context_dilations (the config.json of every earlier
    # distnav, which still reads it) and loads as the plain UNet
    plain = save_export(random_net(UNetConfig(width=4)), tmp_path / "plain",
                        ExportConfig(network=UNetConfig(width=4), partition_m=DEFAULT_PARTITION_M))
    assert "context_dilations" not in json.loads((plain / "config.json").read_text())["network"]
    assert load_export(plain)[1].network.context_dilations == ()


def test_nearest_upsampling_is_recorded_and_older_exports_are_bilinear(tmp_path):
    """UNetConfig.upsample: "nearest" repeats each coarse cell over the 2 x 2 it covers
    before the skip is concatenated; it round-trips through an export, and a config.json
    without the field (every export before it) is the bilinear network."""
    cfg = UNetConfig(width=4, upsample="nearest")
    net = random_net(cfg, seed=6)
    x = torch.rand(2, 8, 6, 6)
    up = net._up(x[:, :, :3, :3], x)
    torch.testing.assert_close(up[:, :8], x[:, :, :3, :3].repeat_interleave(2, 2).repeat_interleave(2, 3))
    assert torch.equal(up[:, 8:], x)
    folder = save_export(net, tmp_path / "n", ExportConfig(network=cfg, partition_m=DEFAULT_PARTITION_M))
    assert json.loads((folder / "config.json").read_text())["network"]["upsample"] == "nearest"
    loaded, ecfg = load_export(folder)
    assert ecfg.network == cfg
    maps = torch.rand(1, 17, 48, 48)
    with torch.no_grad():
        assert torch.equal(net(maps), loaded(maps))
        bilinear = DistanceUNet(UNetConfig(width=4))
        bilinear.load_state_dict(net.state_dict())
        assert not torch.equal(bilinear.eval()(maps), loaded(maps))  # the same weights, another network
    # a bilinear export writes no upsample field (the config.json of every earlier distnav)
    plain = save_export(random_net(UNetConfig(width=4)), tmp_path / "b",
                        ExportConfig(network=UNetConfig(width=4), partition_m=DEFAULT_PARTITION_M))
    assert "upsample" not in json.loads((plain / "config.json").read_text())["network"]
    assert load_export(plain)[1].network.upsample == "bilinear"
    # the field is part of what the weights mean: a config.json edited to drop it is refused
    edit_config(folder, lambda d: d["network"].pop("upsample"))
    with pytest.raises(ValueError, match="not the config the weights"):
        load_export(folder)


@pytest.mark.parametrize(
    "kwargs", [{"num_bins": 1}, {"num_bins": -1}, {"width": 0}, {"in_channels": 0}, {"num_targets": 0},
               {"context_dilations": (2, 0)}, {"context_dilations": (2.5,)}, {"context_dilations": (True,)},
               {"upsample": "cubic"}]
)
def test_bad_unet_config_raises(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        UNetConfig(**kwargs)


# --------------------------------------------------------------------------- labels and losses


def test_bins_from_distance_on_hand_values_of_the_default_partition():
    d = torch.tensor([0.0, 0.5, 0.999, 1.0, 1.5, 2.0, 3.99, 4.0, 7.9, 8.0, 100.0, math.inf])
    assert bins_from_distance(d, DEFAULT_PARTITION_M).tolist() == [0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 4]
    assert bins_from_distance(d, DEFAULT_PARTITION_M).dtype == torch.int64


@pytest.mark.parametrize("partition", PAPER_PARTITIONS_M)
def test_bins_from_distance_matches_datagen_bins(partition):
    edges = [e for e in partition if math.isfinite(e)]
    values = [0.0, 0.25, 1e4, math.inf]
    for e in edges:
        values += [e - 0.25, e, e + 0.25]
    d = np.asarray(values, dtype=np.float32).reshape(1, 1, -1)
    ours = bins_from_distance(torch.from_numpy(d), partition)
    assert ours.shape == d.shape
    assert ours.numpy().tolist() == distance_to_bins(d, partition).astype(np.int64).tolist()
    # on a whole random map as well
    rng = np.random.default_rng(0)
    big = rng.uniform(0, 15, (6, 20, 20)).astype(np.float32)
    big[:, ::3] = np.inf
    assert np.array_equal(bins_from_distance(torch.from_numpy(big), partition).numpy(), distance_to_bins(big, partition))


def hand_weighted_ce(logits, bins, mask, weights) -> float:
    b, t, _, h, w = logits.shape
    per_target = []
    for ti in range(t):
        total, count = 0.0, 0
        for bi in range(b):
            for r in range(h):
                for c in range(w):
                    if not mask[bi, r, c]:
                        continue
                    z = logits[bi, ti, :, r, c].astype(np.float64)
                    k = int(bins[bi, ti, r, c])
                    ce = -(z[k] - np.log(np.exp(z).sum()))
                    total += weights[k] * ce
                    count += 1
        per_target.append(total / count if count else 0.0)
    return float(np.mean(per_target))


def random_case(seed: int, b=2, t=3, nb=4, h=3, w=5):
    g = torch.Generator().manual_seed(seed)
    logits = torch.randn(b, t, nb, h, w, generator=g)
    bins = torch.randint(0, nb, (b, t, h, w), generator=g)
    mask = torch.rand(b, h, w, generator=g) < 0.5
    return logits, bins, mask


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_weighted_ce_loss_equals_a_hand_computation(seed):
    logits, bins, mask = random_case(seed)
    weights = bin_weights(4)
    assert weights.tolist() == pytest.approx([5.0, 11 / 3, 7 / 3, 1.0])
    loss = weighted_ce_loss(logits, bins, mask, weights)
    assert float(loss) == pytest.approx(hand_weighted_ce(logits.numpy(), bins.numpy(), mask.numpy(), weights.numpy()), rel=1e-5)


def test_default_bin_weights_are_5_to_1():
    assert bin_weights(5).tolist() == [5.0, 4.0, 3.0, 2.0, 1.0]
    assert np.allclose(class_weights(3), [5, 3, 1])


def test_cells_outside_the_mask_change_nothing_and_get_no_gradient():
    logits, bins, mask = random_case(4)
    weights = bin_weights(4)
    logits.requires_grad_(True)
    loss = weighted_ce_loss(logits, bins, mask, weights)
    loss.backward()
    outside = ~mask.unsqueeze(1).unsqueeze(1).expand_as(logits)
    assert outside.any() and (~outside).any()
    assert torch.all(logits.grad[outside] == 0)
    assert logits.grad[~outside].abs().sum() > 0
    # anything at all outside the mask: logits and labels
    wild = logits.detach().clone()
    wild[outside] = 1e4 * torch.randn(int(outside.sum()))
    other_bins = torch.where(mask.unsqueeze(1).expand_as(bins), bins, (bins + 1) % 4)
    assert torch.equal(weighted_ce_loss(wild, other_bins, mask, weights), loss.detach())


def test_losses_on_the_masked_cells_equal_the_whole_map_computation():
    """The losses gather B_exp's cells (MaskedCells) instead of computing every cell: the
    same value and gradient as the whole-map error under masked_mean, with pair weights, a
    target without any masked cell of positive weight, and for the regression loss."""
    g = torch.Generator().manual_seed(3)
    logits = torch.randn(3, 6, 5, 12, 16, generator=g, requires_grad=True)
    bins = torch.randint(0, 5, (3, 6, 12, 16), generator=g)
    mask = torch.rand(3, 12, 16, generator=g) < 0.25
    pair = torch.rand(3, 6, generator=g)
    pair[:, 4] = 0.0  # target 4 weighs nothing anywhere
    w = bin_weights(5)
    for pw in (None, pair):
        whole = masked_mean(weighted_ce(logits, bins, w), mask, pw)
        cells = weighted_ce_loss(logits, bins, mask, w, pw)
        assert float(cells) == pytest.approx(float(whole), rel=1e-6)
        g_whole, = torch.autograd.grad(whole, logits)
        g_cells, = torch.autograd.grad(cells, logits)
        torch.testing.assert_close(g_cells, g_whole, rtol=1e-5, atol=1e-8)
    c = MaskedCells(mask)
    assert c.take(bins).shape == (int(mask.sum()), 6) and c.take(logits).shape == (int(mask.sum()), 6, 5)
    b, r, col = mask.nonzero(as_tuple=True)
    assert torch.equal(c.take(bins)[7], bins[b[7], :, r[7], col[7]])
    pred = torch.rand(3, 6, 12, 16, generator=g, requires_grad=True) * 10
    dist = torch.rand(3, 6, 12, 16, generator=g) * 14
    dist[0, 1, :3] = math.inf
    whole = masked_mean(huber_error(pred, dist, 12.0), mask, pair)
    assert float(regression_loss(pred, dist, mask, 12.0, pair_weight=pair)) == pytest.approx(float(whole), rel=1e-6)


def test_empty_mask_gives_zero_loss_not_nan():
    logits, bins, mask = random_case(5)
    logits.requires_grad_(True)
    empty = torch.zeros_like(mask)
    loss = weighted_ce_loss(logits, bins, empty, bin_weights(4))
    assert float(loss.detach()) == 0.0
    loss.backward()
    assert torch.all(logits.grad == 0)
    pred = torch.zeros(2, 3, 3, 5, requires_grad=True)
    reg = regression_loss(pred, torch.full((2, 3, 3, 5), math.inf), empty, 12.0)
    assert float(reg.detach()) == 0.0
    assert float(masked_mean(torch.ones(2, 3, 3, 5), empty)) == 0.0


def test_regression_loss_treats_inf_as_the_maximum_distance():
    g = torch.Generator().manual_seed(0)
    pred = torch.rand(1, 2, 4, 4, generator=g) * 14
    dist = torch.rand(1, 2, 4, 4, generator=g) * 10
    dist[0, 0, :2] = math.inf
    dist[0, 1, 3, 3] = 20.0  # beyond the maximum: clipped too
    mask = torch.ones(1, 4, 4, dtype=torch.bool)
    mask[0, 0, 0] = False
    loss = regression_loss(pred, dist, mask, max_distance_m=12.0)
    assert torch.isfinite(loss)
    clipped = torch.where(torch.isinf(dist) | (dist > 12.0), torch.tensor(12.0), dist)
    assert torch.equal(loss, regression_loss(pred, clipped, mask, max_distance_m=12.0))
    # by hand: Huber (delta 1 m) per masked cell, mean per target, then over targets
    err = (pred - clipped).abs()
    hub = torch.where(err < 1.0, 0.5 * err**2, err - 0.5)
    m = mask.unsqueeze(1).expand_as(hub)
    per_target = [hub[:, t][m[:, t]].mean() for t in range(2)]
    assert float(loss) == pytest.approx(float(sum(per_target) / 2), rel=1e-6)


def test_confusion_and_its_metrics_on_a_hand_built_example():
    # 1 sample, 2 targets, 1 x 5 cells, 3 bins; the last cell is outside the mask
    true = torch.tensor([[[[0, 1, 2, 2, 0]], [[1, 1, 0, 2, 2]]]])
    pred = torch.tensor([[[[0, 2, 2, 1, 1]], [[1, 0, 0, 2, 0]]]])
    mask = torch.tensor([[[True, True, True, True, False]]])
    conf = confusion(pred, true, mask, 3)
    assert conf.shape == (2, 3, 3) and conf.dtype == torch.int64
    expected = torch.zeros(2, 3, 3, dtype=torch.int64)
    for t, cells in enumerate([[(0, 0), (1, 2), (2, 2), (2, 1)], [(1, 1), (1, 0), (0, 0), (2, 2)]]):
        for tb, pb in cells:
            expected[t, tb, pb] += 1
    assert torch.equal(conf, expected)
    m = confusion_metrics(conf)
    # pooled over targets: rows = true bin, columns = predicted bin
    pooled = expected.sum(0).double()  # [[2,0,0],[1,1,1],[0,1,2]]
    assert pooled.tolist() == [[2, 0, 0], [1, 1, 1], [0, 1, 2]]
    assert m["precision"].tolist() == pytest.approx([2 / 3, 1 / 2, 2 / 3])
    assert m["recall"].tolist() == pytest.approx([1.0, 1 / 3, 2 / 3])
    assert float(m["mean_precision"]) == pytest.approx((2 / 3 + 1 / 2 + 2 / 3) / 3)
    assert float(m["mean_recall"]) == pytest.approx((1 + 1 / 3 + 2 / 3) / 3)
    assert m["target_accuracy"].tolist() == pytest.approx([2 / 4, 3 / 4])


def test_confusion_metrics_of_an_empty_confusion_are_zero_not_nan():
    m = confusion_metrics(torch.zeros(6, 5, 5, dtype=torch.int64))
    assert all(torch.isfinite(v).all() for v in m.values())
    assert float(m["mean_precision"]) == 0.0


# --------------------------------------------------------------------------- export


def random_net(cfg: UNetConfig, seed: int = 0) -> DistanceUNet:
    torch.manual_seed(seed)
    net = DistanceUNet(cfg)
    with torch.no_grad():
        for mod in net.modules():
            if isinstance(mod, torch.nn.BatchNorm2d):
                mod.running_mean.uniform_(-0.5, 0.5)
                mod.running_var.uniform_(0.5, 2.0)
                mod.weight.uniform_(0.5, 1.5)
                mod.bias.uniform_(-0.2, 0.2)
                mod.num_batches_tracked.fill_(7)
    return net.eval()


def export_of(net: DistanceUNet, folder: Path) -> Path:
    return save_export(net, folder, ExportConfig(network=net.config, partition_m=DEFAULT_PARTITION_M))


@pytest.fixture
def export_dir(tmp_path) -> Path:
    net = random_net(UNetConfig(width=4))
    return save_export(net, tmp_path / "export", ExportConfig(network=net.config, partition_m=DEFAULT_PARTITION_M,
                                                              provenance={"note": "test"}))


@pytest.mark.parametrize("regression", [False, True])
def test_export_round_trip_is_bit_identical(tmp_path, regression):
    cfg = UNetConfig(width=4, num_bins=0 if regression else 5)
    net = random_net(cfg, seed=3)
    part = None if regression else DEFAULT_PARTITION_M
    save_export(net, tmp_path / "e", ExportConfig(network=cfg, partition_m=part, max_distance_m=10.0))
    loaded, ecfg = load_export(tmp_path / "e")
    assert not loaded.training
    assert ecfg.network == cfg and ecfg.partition_m == part and ecfg.max_distance_m == 10.0
    own, back = net.state_dict(), loaded.state_dict()
    assert own.keys() == back.keys()
    for k in own:
        assert own[k].dtype == back[k].dtype and torch.equal(own[k], back[k]), k
    x = torch.rand(2, 17, 48, 48)
    with torch.no_grad():
        assert torch.equal(net(x), loaded(x))
    raw = json.loads((tmp_path / "e" / "config.json").read_text())
    assert raw["format_version"] == EXPORT_VERSION
    assert raw["partition_m"] == (None if regression else [1.0, 2.0, 4.0, 8.0, "inf"])


def edit_config(folder: Path, fn) -> Path:
    p = folder / "config.json"
    d = json.loads(p.read_text())
    fn(d)
    p.write_text(json.dumps(d))
    return p


def test_export_of_another_format_version_is_refused(export_dir):
    p = edit_config(export_dir, lambda d: d.update(format_version=EXPORT_VERSION + 1))
    with pytest.raises(ValueError, match=rf"{p}.*format_version {EXPORT_VERSION + 1}"):
        load_export(export_dir)


def test_export_without_partition_is_refused(export_dir):
    p = edit_config(export_dir, lambda d: d.pop("partition_m"))
    with pytest.raises(ValueError, match=rf"{p}.*partition_m"):
        load_export(export_dir)


def test_export_whose_partition_contradicts_the_head_is_refused(export_dir):
    p = edit_config(export_dir, lambda d: d.update(partition_m=[1.0, 2.0, "inf"]))
    with pytest.raises(ValueError, match=rf"{p}.*3 bins"):
        load_export(export_dir)


def test_export_whose_architecture_contradicts_the_weights_is_refused(export_dir):
    edit_config(export_dir, lambda d: d["network"].update(width=8))
    with pytest.raises(ValueError, match=r"model\.safetensors does not match the architecture in config\.json.*wrong shape"):
        load_export(export_dir)


@pytest.mark.parametrize("name", ["config.json", "model.safetensors"])
def test_export_with_a_missing_file_is_refused(export_dir, name):
    (export_dir / name).unlink()
    with pytest.raises(FileNotFoundError, match=rf"{export_dir}.*missing {name}"):
        load_export(export_dir)


def test_export_with_broken_json_is_refused(export_dir):
    (export_dir / "config.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"config\.json: not valid JSON"):
        load_export(export_dir)


def test_loading_an_export_does_not_import_lightning(export_dir):
    code = ("import model.export, sys; from model.export import load_export; "
            f"load_export({str(export_dir)!r}); print('lightning' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120,
                         check=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


# --------------------------------------------------------------------------- dataset and data module


def _store_keys(n_stores: int, n_houses: int, shards_per_house: int = 3) -> tuple[list, dict]:
    """Keys of n_stores x n_houses x shards_per_house; the same seed number in every store is
    a house of its own."""
    keys, house = [], {}
    for si in range(n_stores):
        for h in range(n_houses):
            for j in range(shards_per_house):
                k = (si, h * shards_per_house + j)
                keys.append(k)
                house[k] = (si, 100 + h)
    return keys, house


def test_split_by_house_is_disjoint_complete_and_seeded():
    keys, house = _store_keys(2, 5)
    train, val = split_by_house(keys, house, 0.3, seed=1)
    assert sorted(train + val) == sorted(keys)
    assert {house[k] for k in train}.isdisjoint({house[k] for k in val})
    assert len({house[k] for k in val if k[0] == 0}) == len({house[k] for k in val if k[0] == 1}) == 2  # round(0.3 * 5)
    assert split_by_house(keys, house, 0.3, seed=1) == (train, val)
    others = {tuple(split_by_house(keys, house, 0.3, seed=s)[1]) for s in range(2, 8)}
    assert len(others | {tuple(val)}) > 1
    # a tiny fraction still holds out one house of each store, and never all of them
    _, v = split_by_house(keys, house, 0.01, seed=0)
    assert sorted({house[k][0] for k in v}) == [0, 1] and len({house[k] for k in v}) == 2
    t, v = split_by_house(keys[:3], house, 0.5, seed=0)  # one house only: all of it trains
    assert t == keys[:3] and v == []


def test_appending_a_store_keeps_the_validation_houses_of_the_first():
    """A model trained on store 0 and continued on stores 0 + 1 (stage 5 of make reproduce) must not
    meet a validation house it trained on: store 0's validation houses are the same with or
    without store 1, and come first in the validation shards."""
    keys, house = _store_keys(2, 40, shards_per_house=2)
    first = [k for k in keys if k[0] == 0]
    for seed in range(5):
        train0, val0 = split_by_house(first, house, 0.1, seed)
        train, val = split_by_house(keys, house, 0.1, seed)
        assert [k for k in val if k[0] == 0] == val0 and val[: len(val0)] == val0
        assert [k for k in train if k[0] == 0] == train0
        assert len({house[k] for k in val if k[0] == 1}) == 4
        assert {house[k] for k in val0}.isdisjoint({house[k] for k in train})


def test_list_shards_and_the_split_of_a_real_store(tiny_model_store):
    keys, house = list_shards([str(tiny_model_store)])
    root = open_store(tiny_model_store)
    assert keys == [(0, s) for s in range(4)]
    assert [house[k][1] for k in keys] == [int(root["house"][2 * s]) for s in range(4)]
    train, val = split_by_house(keys, house, 0.1, seed=0)
    assert len(val) == 1 and len(train) == 3
    assert {house[k] for k in train}.isdisjoint({house[k] for k in val})


def load_plain(store: Path) -> list[dict[str, torch.Tensor]]:
    keys, _ = list_shards([str(store)])
    return list(ShardSamples([str(store)], keys, shuffle=False, augment=False))


def test_shard_samples_yield_the_stored_map_its_gt_and_its_frontier_mask(tiny_model_store):
    samples = load_plain(tiny_model_store)
    root = open_store(tiny_model_store)
    cache = HouseGTCache(root)
    assert len(samples) == root["maps"].shape[0] == 8
    masks_nonempty = 0
    for i, s in enumerate(samples):
        assert set(s) == {"map", "distance", "mask"}
        assert s["map"].dtype == torch.uint8 and tuple(s["map"].shape) == (17, 240, 240)
        assert s["distance"].dtype == torch.float16 and tuple(s["distance"].shape) == (6, 240, 240)
        assert s["mask"].dtype == torch.bool and tuple(s["mask"].shape) == (240, 240)
        m = unpack_maps(root["maps"][i])
        assert np.array_equal(s["map"].numpy(), m.astype(np.uint8))
        assert set(np.unique(s["map"].numpy())) <= {0, 1}
        gt = cache.local_gt(int(root["house"][i]), root["window_rc"][i]).astype(np.float16)
        assert np.array_equal(s["distance"].numpy(), gt)
        assert np.isinf(gt).any() and np.isfinite(gt).any()
        # channel 0 obstacle, channel 1 explored
        assert np.array_equal(s["mask"].numpy(), near_frontier_mask(m[1], m[0], 1.0, 0.05))
        masks_nonempty += bool(s["mask"].any())
    assert masks_nonempty == len(samples)


DIHEDRAL = [(k, flip) for k in range(4) for flip in (False, True)]


def dihedral(a: np.ndarray, k: int, flip: bool) -> np.ndarray:
    a = np.rot90(a, k, axes=(-2, -1))
    return a[..., ::-1] if flip else a


def test_augmentation_is_one_rotation_and_flip_for_all_arrays():
    rng = np.random.default_rng(0)
    sample = {"map": rng.integers(0, 2, (3, 6, 6), dtype=np.uint8),
              "distance": rng.uniform(0, 9, (2, 6, 6)).astype(np.float16),
              "mask": rng.random((6, 6)) < 0.5}
    seen = set()
    for seed in range(60):
        draw = np.random.default_rng(seed)
        k, flip = int(draw.integers(4)), bool(draw.integers(2))
        out = ShardSamples._augment(sample, np.random.default_rng(seed))
        for name, arr in sample.items():
            assert out[name].dtype == arr.dtype and out[name].flags["C_CONTIGUOUS"]
            assert np.array_equal(out[name], dihedral(arr, k, flip)), (name, k, flip)
        seen.add((k, flip))
    assert seen == set(DIHEDRAL)


def test_augmented_samples_stay_consistent(tiny_model_store):
    plain = load_plain(tiny_model_store)
    keys, _ = list_shards([str(tiny_model_store)])
    aug = list(ShardSamples([str(tiny_model_store)], keys, shuffle=False, augment=True, seed=5))
    assert len(aug) == len(plain)
    used = set()
    for p, a in zip(plain, aug):
        pm, am = p["map"].numpy(), a["map"].numpy()
        found = [t for t in DIHEDRAL if np.array_equal(dihedral(pm, *t), am)]
        assert found, "the augmented map is no rotation/flip of the stored one"
        t = found[0]
        used.add(t)
        assert np.array_equal(dihedral(p["distance"].numpy(), *t), a["distance"].numpy())
        assert np.array_equal(dihedral(p["mask"].numpy(), *t), a["mask"].numpy())
        am_bool = am.astype(bool)
        assert np.array_equal(a["mask"].numpy(), near_frontier_mask(am_bool[1], am_bool[0], 1.0, 0.05))
    assert used - {(0, False)}, "no sample was actually transformed"


def fake_shards(store: Path, n: int = 20, **kw) -> ShardSamples:
    """Shard keys that are never read: only their order is under test."""
    return ShardSamples([str(store)], [(0, i) for i in range(n)], **kw)


def test_each_epoch_reshuffles_the_shards_deterministically(tiny_model_store, monkeypatch):
    ds = fake_shards(tiny_model_store, seed=3)
    orders = [ds.my_shards(e) for e in range(4)]
    assert all(sorted(o) == [(0, i) for i in range(20)] for o in orders)
    assert len({tuple(o) for o in orders}) == 4
    again = fake_shards(tiny_model_store, seed=3)
    assert [again.my_shards(e) for e in range(4)] == orders
    assert fake_shards(tiny_model_store, seed=4).my_shards(0) != orders[0]
    # each iteration is the next epoch
    read: list = []
    monkeypatch.setattr(ds, "read_shard", lambda key: read.append(key) or [])
    for e in range(3):
        read.clear()
        assert list(ds) == []
        assert read == orders[e]
    fixed = fake_shards(tiny_model_store, shuffle=False)
    assert fixed.my_shards(0) == fixed.my_shards(5) == [(0, i) for i in range(20)]


def test_loader_workers_and_ranks_see_disjoint_shards(tiny_model_store, monkeypatch):
    ds = fake_shards(tiny_model_store, n=21, seed=1)
    for epoch in range(3):
        parts = []
        for wid in range(2):
            monkeypatch.setattr(dataset_mod, "get_worker_info", lambda w=wid: SimpleNamespace(id=w, num_workers=2))
            parts.append(ds.my_shards(epoch))
        assert set(parts[0]).isdisjoint(parts[1])
        assert sorted(parts[0] + parts[1]) == [(0, i) for i in range(21)]
    monkeypatch.setattr(dataset_mod, "get_worker_info", lambda: None)
    ranks = []
    for rank in range(2):
        monkeypatch.setattr(ds, "_rank", lambda r=rank: (r, 2))
        ranks.append(ds.my_shards(0))
    # equal shard counts per rank (else DDP hangs): 21 shards -> 10 each, one left out
    assert len(ranks[0]) == len(ranks[1]) == 10 and set(ranks[0]).isdisjoint(ranks[1])


def test_two_real_loader_workers_yield_every_sample_once(tiny_model_store):
    plain = load_plain(tiny_model_store)
    keys, _ = list_shards([str(tiny_model_store)])
    ds = ShardSamples([str(tiny_model_store)], keys, shuffle=True, seed=2, shards_in_buffer=1)
    loader = DataLoader(ds, batch_size=None, num_workers=2)
    got = [s["map"].numpy().tobytes() + s["distance"].numpy().tobytes() for s in loader]
    want = [s["map"].numpy().tobytes() + s["distance"].numpy().tobytes() for s in plain]
    assert sorted(got) == sorted(want)


def test_prepare_data_refuses_a_store_without_a_complete_shard(tmp_path, tiny_model_store):
    empty = tmp_path / "empty.zarr"
    create_store(empty, StoreLayout(num_shards=2, samples_per_shard=1), {})
    dm = DistanceDataModule(stores=[str(tiny_model_store), str(empty)], num_workers=0)
    with pytest.raises(ValueError, match=rf"store {empty} has no complete shard"):
        dm.prepare_data()
    DistanceDataModule(stores=[str(tiny_model_store)], num_workers=0).prepare_data()


def test_data_module_setup_splits_by_house(tiny_model_store):
    dm = DistanceDataModule(stores=[str(tiny_model_store)], num_workers=0, batch_size=3, val_fraction=0.5, seed=0,
                            pin_memory=False)
    dm.setup("fit")
    _, house = list_shards([str(tiny_model_store)])
    tr, va = dm.train_set, dm.val_set
    assert len(tr.shards) == len(va.shards) == 2
    assert {house[k] for k in tr.shards}.isdisjoint({house[k] for k in va.shards})
    assert tr.augment and tr.shuffle and not va.augment and not va.shuffle
    batch = next(iter(dm.train_dataloader()))
    assert tuple(batch["map"].shape) == (3, 17, 240, 240) and tuple(batch["mask"].shape) == (3, 240, 240)
    assert len(list(dm.val_dataloader())) == 2  # 4 samples in batches of 3


@pytest.mark.parametrize("kwargs", [{"stores": []}, {"batch_size": 0}, {"num_workers": -1}, {"val_fraction": 1.0}])
def test_bad_data_settings_raise(kwargs):
    with pytest.raises(ValueError):
        DistanceDataModule(**kwargs)


def test_the_shipped_export_loads_and_predicts():
    """data/exports/shipped is committed (the navigator runs without training first), and no
    training run writes there (every YAML's export_dir is data/exports/<its own name>)."""
    from pathlib import Path

    import yaml

    from model.export import load_export

    repo = Path(__file__).parents[1]
    folder = repo / "data" / "exports" / "shipped"
    for config in (repo / "model" / "configs").glob("*.yaml"):
        assert yaml.safe_load(config.read_text()).get("export_dir") != "data/exports/shipped", config
    net, cfg = load_export(folder)
    assert cfg.partition_m == (1.0, 2.0, 4.0, 8.0, float("inf"))
    assert "command" in cfg.provenance and cfg.provenance["metrics"]["val_mean_precision"] > 0.3
    out = net(torch.zeros(1, 17, 240, 240))
    assert out.shape == (1, 30, 240, 240) and torch.isfinite(out).all()


@pytest.mark.filterwarnings("ignore:You are trying to `self.log\\(\\)`")  # the step called without a Trainer
@pytest.mark.parametrize("regression", [False, True], ids=["bins", "regression"])
def test_the_training_step_runs_the_head_on_b_exps_cells_with_the_whole_maps_loss_and_gradients(regression):
    """The training step computes the 1 x 1 head on B_exp's cells only (DistanceUNet.head_at):
    the same loss and gradients as the whole-map output under masked_mean, with pair weights
    (a target on the map) and the near-reading cost."""
    from model.losses import near_cost, target_seen
    from model.train.module import DistanceModel

    torch.manual_seed(0)
    m = DistanceModel(width=4, regression=regression, seen_target_weight=2.0, near_cost_weight=0.0 if regression else 0.5,
                      log_images=False)
    g = torch.Generator().manual_seed(1)
    maps = (torch.rand(2, 17, 240, 240, generator=g) < 0.05).to(torch.uint8)
    maps[1, 2:8] = 0
    maps[0, 3, 100, 100] = 1  # sample 0 sees target 1, sample 1 sees none
    dist = torch.rand(2, 6, 240, 240, generator=g) * 14
    dist[:, 5, :50] = math.inf
    mask = torch.rand(2, 240, 240, generator=g) < 0.3
    batch = {"map": maps, "distance": dist, "mask": mask}
    params = [p for p in m.parameters() if p.requires_grad]
    loss = m._common_step(batch, "train", 0)
    grads = torch.autograd.grad(loss, params)
    out = m(maps)  # the whole map, as validation computes it
    pw = torch.where(target_seen(maps, 6), 2.0, 1.0)
    if regression:
        ref = masked_mean(huber_error(out, dist, m.hparams.max_distance_m), mask, pw)
    else:
        bins = bins_from_distance(dist, m.partition)
        err = weighted_ce(out, bins, m.weights)
        flat = near_cost(out.permute(0, 3, 4, 1, 2).reshape(-1, 6, 5), bins.permute(0, 2, 3, 1).reshape(-1, 6))
        ref = masked_mean(err + 0.5 * flat.view(2, 240, 240, 6).permute(0, 3, 1, 2), mask, pw)
    ref_grads = torch.autograd.grad(ref, params)
    assert float(loss.detach()) == pytest.approx(float(ref.detach()), rel=1e-5)
    for a, b in zip(grads, ref_grads, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6)
    # the head on gathered cells is the 1 x 1 head's output there
    feats = m.net.features(m._input(maps))
    c = MaskedCells(mask)
    torch.testing.assert_close(m.net.head_at(c.take(feats)), c.take(out), rtol=1e-5, atol=1e-6)
