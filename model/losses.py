"""Labels, losses and metrics of the distance model (DESIGN.md sections 2 and 3).

- Bins come from the stored continuous distance at load time, for any partition.
- The classification loss is pixel-wise cross-entropy, weighted 5 (nearest bin) .. 1
  (farthest), taken only on B_exp (cells within 1 m of the exploration frontier) and
  averaged over those cells, per target group, then over targets.
- The regression variant predicts metres per target; its loss is a masked Huber loss on
  the distance clipped to `max_distance_m` (+inf counts as that maximum).
- Pairs (sample, target) may be weighted (`pair_weight`, (B, T)): the navigator asks for the
  distance to a target only while none of it is on its map, and `target_seen` tells the
  pairs whose target already is (their distance is a distance transform of the map).
- An optional cost on reading a cell nearer than it is (`near_cost`, weighed by the model's
  `near_cost_weight`, default 0): the expected number of bins by which the prediction
  falls short of the true bin. Such a reading sends the navigator after a goal that is
  not there; reading a cell farther than it is only delays it.
- Metrics: a bin confusion matrix accumulated over B_exp, from which per-bin precision and
  recall (the paper's table I) and per-target accuracy follow.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F

from datagen.world.bins import class_weights, validate_partition


def bins_from_distance(distance_m: torch.Tensor, partition_m: Sequence[float]) -> torch.Tensor:
    """int64 bin index per cell; +inf falls in the last bin (same rule as datagen.world.bins)."""
    edges = torch.tensor(validate_partition(partition_m)[:-1], dtype=distance_m.dtype, device=distance_m.device)
    return torch.bucketize(distance_m, edges, right=True)


def target_seen(maps: torch.Tensor, n_targets: int, first_channel: int = 2) -> torch.Tensor:
    """(B, T) bool: whether any cell of target t's channel (first_channel + t) is on the map."""
    return maps[:, first_channel : first_channel + n_targets].flatten(2).any(-1).bool()  # uint8 maps: any() is uint8


def masked_mean(values: torch.Tensor, mask: torch.Tensor, pair_weight: torch.Tensor | None = None) -> torch.Tensor:
    """Mean of `values` over the masked cells of each target group, then over targets.

    values (B, T, H, W); mask (B, H, W); pair_weight (B, T) or None (all 1): a weighted
    mean per target over the samples' masked cells. A target without a masked cell of
    positive weight in the batch gives 0 (and no gradient), not NaN.
    """
    m = mask.unsqueeze(1).to(values.dtype)
    if pair_weight is not None:
        m = m * pair_weight.to(values.dtype)[:, :, None, None]
    count = m.sum(dim=(0, 2, 3)).clamp_min(1.0)
    per_target = (values * m).sum(dim=(0, 2, 3)) / count
    return per_target.mean()


class MaskedCells:
    """The cells of B_exp of a batch, gathered once: losses are computed on these alone
    (B_exp is a small part of the map, so a whole-map cross-entropy spends most of its
    log-softmax and its backward on cells the mask then drops). The result equals the
    whole-map computation followed by masked_mean, up to the order of the sums.

        cells = MaskedCells(mask)                      # mask (B, H, W) bool
        err = weighted_ce(cells.take(logits), cells.take(bins), weights)   # (N, T)
        loss = cells.mean(err, pair_weight)            # as masked_mean(whole-map err, mask, pair_weight)
    """

    def __init__(self, mask: torch.Tensor):
        self.batch = mask.shape[0]
        self.b, self.r, self.c = mask.bool().nonzero(as_tuple=True)

    def take(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, T, ..., H, W) -> (N, T, ...): its values at the masked cells."""
        dims = list(range(x.dim()))
        return x.permute(0, dims[-2], dims[-1], *dims[1:-2])[self.b, self.r, self.c]

    def mean(self, err: torch.Tensor, pair_weight: torch.Tensor | None = None) -> torch.Tensor:
        """masked_mean of the per-cell error `err` (N, T): per target over the masked cells
        (weighted by the pairs' weights), then over targets; 0 for a target without one."""
        w = torch.ones(self.batch, err.shape[1], dtype=err.dtype, device=err.device) if pair_weight is None else pair_weight.to(err.dtype)
        w = w[self.b]
        count = w.sum(0).clamp_min(1.0)
        return ((err * w).sum(0) / count).mean()


def weighted_ce(logits: torch.Tensor, bins: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """Per-cell class-weighted cross-entropy (B, T, H, W) of logits (B, T, n_b, H, W) against
    bins (B, T, H, W) int64; or, on gathered cells (MaskedCells.take), (N, T) of logits
    (N, T, n_b) against bins (N, T)."""
    if logits.dim() == 3:
        n, t, nb = logits.shape
        ce = F.cross_entropy(logits.reshape(n * t, nb).float(), bins.reshape(n * t), reduction="none")
        return ce.view(n, t) * weights[bins]
    b, t, nb, h, w = logits.shape
    ce = F.cross_entropy(logits.reshape(b * t, nb, h, w).float(), bins.reshape(b * t, h, w), reduction="none")
    return ce.view(b, t, h, w) * weights[bins]


def weighted_ce_loss(logits: torch.Tensor, bins: torch.Tensor, mask: torch.Tensor, weights: torch.Tensor,
                     pair_weight: torch.Tensor | None = None) -> torch.Tensor:
    """logits (B, T, n_b, H, W), bins (B, T, H, W) int64, mask (B, H, W) bool; computed on
    the masked cells only (MaskedCells)."""
    cells = MaskedCells(mask)
    return cells.mean(weighted_ce(cells.take(logits), cells.take(bins), weights), pair_weight)


def near_cost(logits: torch.Tensor, bins: torch.Tensor) -> torch.Tensor:
    """Per-cell expected shortfall in bins, sum_k p_k * max(y - k, 0), of logits (N, T, n_b)
    against bins (N, T) int64 (gathered cells, MaskedCells.take): 0 where all the probability
    is on the true bin or farther ones, y where it is all on the nearest bin."""
    p = torch.softmax(logits.float(), dim=-1)
    k = torch.arange(logits.shape[-1], device=logits.device)
    shortfall = (bins.unsqueeze(-1) - k).clamp_min(0).to(p.dtype)
    return (p * shortfall).sum(-1)


def huber_error(pred_m: torch.Tensor, distance_m: torch.Tensor, max_distance_m: float, huber_delta_m: float = 1.0) -> torch.Tensor:
    """Per-cell Huber error (B, T, H, W) against the distance clipped to max_distance_m."""
    target = distance_m.clamp(max=max_distance_m)  # +inf -> the maximum
    return F.huber_loss(pred_m.float(), target.float(), reduction="none", delta=huber_delta_m)


def regression_loss(pred_m: torch.Tensor, distance_m: torch.Tensor, mask: torch.Tensor, max_distance_m: float,
                    huber_delta_m: float = 1.0, pair_weight: torch.Tensor | None = None) -> torch.Tensor:
    cells = MaskedCells(mask)
    return cells.mean(huber_error(cells.take(pred_m), cells.take(distance_m), max_distance_m, huber_delta_m), pair_weight)


def bin_weights(n_bins: int, device=None) -> torch.Tensor:
    return torch.as_tensor(class_weights(n_bins), dtype=torch.float32, device=device)


def confusion(pred_bins: torch.Tensor, bins: torch.Tensor, mask: torch.Tensor, n_bins: int) -> torch.Tensor:
    """(T, n_b, n_b) int64 counts [target, true bin, predicted bin] over the masked cells;
    mask (B, H, W) for every target alike or (B, T, H, W) per target."""
    t = bins.shape[1]
    m = mask.unsqueeze(1).expand_as(bins) if mask.dim() == 3 else mask
    tgt = torch.arange(t, device=bins.device).view(1, t, 1, 1).expand_as(bins)
    idx = (tgt[m] * n_bins + bins[m]) * n_bins + pred_bins[m]
    return torch.bincount(idx, minlength=t * n_bins * n_bins).view(t, n_bins, n_bins)


def confusion_metrics(conf: torch.Tensor) -> dict[str, torch.Tensor]:
    """Per-bin precision and recall (pooled over targets), their means, per-target accuracy."""
    c = conf.sum(0).double()
    tp = torch.diagonal(c)
    precision = tp / c.sum(0).clamp_min(1)
    recall = tp / c.sum(1).clamp_min(1)
    per_t = conf.double()
    acc = torch.diagonal(per_t, dim1=1, dim2=2).sum(1) / per_t.sum((1, 2)).clamp_min(1)
    return {
        "precision": precision, "recall": recall,
        "mean_precision": precision.mean(), "mean_recall": recall.mean(), "target_accuracy": acc,
    }
