"""The loss on what the navigator asks: (sample, target) pairs whose target is already on
the input map weigh `seen_target_weight` (model/losses.py, model/train/module.py)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from datagen.world.categories import MAP_CHANNELS, NUM_MAP_CHANNELS, TARGET_CATEGORIES
from model.losses import bin_weights, bins_from_distance, confusion, masked_mean, regression_loss, target_seen, weighted_ce_loss
from model.train.module import DistanceModel


def test_target_seen_reads_each_targets_own_channel():
    maps = torch.zeros(3, NUM_MAP_CHANNELS, 6, 6, dtype=torch.uint8)
    maps[0, MAP_CHANNELS.index(TARGET_CATEGORIES[3]), 2, 4] = 1  # one cell of target 3
    maps[1, MAP_CHANNELS.index("obstacle")] = 1  # obstacles, explored and other categories
    maps[1, MAP_CHANNELS.index("explored")] = 1  # say nothing about the targets
    maps[1, 2 + len(TARGET_CATEGORIES):] = 1
    maps[2, 2:2 + len(TARGET_CATEGORIES), 0, 0] = 1
    seen = target_seen(maps, len(TARGET_CATEGORIES))
    assert seen.shape == (3, 6) and seen.dtype == torch.bool
    assert seen[0].tolist() == [False, False, False, True, False, False]
    assert not seen[1].any() and seen[2].all()
    assert MAP_CHANNELS[2:8] == TARGET_CATEGORIES  # the channel rule target_seen uses


def case(seed: int, b=3, t=4, nb=5, h=4, w=6):
    g = torch.Generator().manual_seed(seed)
    logits = torch.randn(b, t, nb, h, w, generator=g)
    bins = torch.randint(0, nb, (b, t, h, w), generator=g)
    mask = torch.rand(b, h, w, generator=g) < 0.6
    pair_weight = torch.tensor([0.0, 0.5, 1.0, 2.0])[torch.randint(0, 4, (b, t), generator=g)]
    return logits, bins, mask, pair_weight


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pair_weight_gives_a_weighted_mean_per_target_then_over_targets(seed):
    logits, bins, mask, pw = case(seed)
    weights = bin_weights(5)
    loss = weighted_ce_loss(logits, bins, mask, weights, pair_weight=pw)
    lp = torch.log_softmax(logits.double(), dim=2).numpy()
    b, t, _, h, w = logits.shape
    per_target = []
    for ti in range(t):
        num = den = 0.0
        for bi in range(b):
            for r in range(h):
                for c in range(w):
                    if mask[bi, r, c]:
                        k = int(bins[bi, ti, r, c])
                        num += float(pw[bi, ti]) * float(weights[k]) * -lp[bi, ti, k, r, c]
                        den += float(pw[bi, ti])
        per_target.append(num / den if den else 0.0)
    assert float(loss) == pytest.approx(np.mean(per_target), rel=1e-5)
    assert torch.equal(weighted_ce_loss(logits, bins, mask, weights, pair_weight=torch.ones_like(pw)),
                       weighted_ce_loss(logits, bins, mask, weights))


def test_zero_weight_pairs_change_nothing_and_get_no_gradient():
    logits, bins, mask, pw = case(3)
    pw[0, 0], pw[1, 2] = 0.0, 1.0
    logits.requires_grad_(True)
    loss = weighted_ce_loss(logits, bins, mask, bin_weights(5), pair_weight=pw)
    loss.backward()
    off = (pw == 0)[:, :, None, None, None].expand_as(logits)
    assert off.any() and torch.all(logits.grad[off] == 0)
    assert logits.grad[~off].abs().sum() > 0
    wild, other = logits.detach().clone(), bins.clone()
    wild[off] = 1e4
    other[(pw == 0)[:, :, None, None].expand_as(bins)] = 0
    assert torch.equal(weighted_ce_loss(wild, other, mask, bin_weights(5), pair_weight=pw), loss.detach())
    # a target with no weighted pair in the batch adds 0, not NaN; the regression loss alike
    none = torch.zeros_like(pw)
    assert float(weighted_ce_loss(logits.detach(), bins, mask, bin_weights(5), pair_weight=none)) == 0.0
    dist = torch.rand(3, 4, 4, 6) * 10
    assert float(regression_loss(torch.zeros(3, 4, 4, 6), dist, mask, 12.0, pair_weight=none)) == 0.0
    assert float(masked_mean(torch.ones(3, 4, 4, 6), mask, pair_weight=pw)) == pytest.approx(1.0)


def test_confusion_takes_a_per_target_mask():
    logits, bins, mask, pw = case(4)
    pred = logits.argmax(2)
    per = mask.unsqueeze(1) & (pw > 0)[:, :, None, None]
    conf = confusion(pred, bins, per, 5)
    for ti in range(4):
        keep = pw[:, ti] > 0
        want = confusion(pred[keep][:, ti : ti + 1], bins[keep][:, ti : ti + 1], mask[keep], 5)[0]
        assert torch.equal(conf[ti], want)
    assert torch.equal(confusion(pred, bins, mask.unsqueeze(1).expand_as(bins), 5), confusion(pred, bins, mask, 5))


def batch_with_a_seen_target(seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    maps = (torch.rand(2, NUM_MAP_CHANNELS, 24, 24, generator=g) < 0.3).to(torch.uint8)
    maps[:, 2:8] = 0
    maps[0, 2 + 1, 5:8, 5:8] = 1  # target 1 (couch) on sample 0's map
    dist = torch.rand(2, 6, 24, 24, generator=g) * 10
    mask = torch.rand(2, 24, 24, generator=g) < 0.5
    return {"map": maps, "distance": dist, "mask": mask}


def test_seen_target_weight_zero_trains_on_the_unseen_pairs_only():
    torch.manual_seed(0)
    model = DistanceModel(width=4, seen_target_weight=0.0, log_images=False, channels_last=False)
    model.eval()
    batch = batch_with_a_seen_target()
    with torch.no_grad():
        loss = model._common_step(batch, "train", 0)
        out = model(batch["map"])
    bins = bins_from_distance(batch["distance"], model.partition)
    unseen = torch.ones(2, 6)
    unseen[0, 1] = 0
    assert float(loss) == pytest.approx(float(weighted_ce_loss(out, bins, batch["mask"], model.weights, unseen)), rel=1e-6)
    assert float(loss) != pytest.approx(float(weighted_ce_loss(out, bins, batch["mask"], model.weights)), rel=1e-4)
    moved = dict(batch, distance=batch["distance"].clone())
    moved["distance"][0, 1] = 0.0  # another label for the seen pair: the loss does not see it
    with torch.no_grad():
        assert float(model._common_step(moved, "train", 0)) == pytest.approx(float(loss), rel=1e-6)
    # the default (1.0) is the loss of DESIGN.md: every pair alike
    plain = DistanceModel(width=4, log_images=False, channels_last=False)
    plain.load_state_dict(model.state_dict())
    plain.eval()
    with torch.no_grad():
        assert float(plain._common_step(batch, "train", 0)) == pytest.approx(
            float(weighted_ce_loss(out, bins, batch["mask"], model.weights)), rel=1e-6)


@pytest.mark.parametrize("bad", [-0.5, float("inf"), float("nan"), "half"])
def test_bad_seen_target_weight_is_refused_naming_it(bad):
    with pytest.raises(ValueError, match="seen_target_weight"):
        DistanceModel(width=4, seen_target_weight=bad)
