"""The cost on reading a cell nearer than it is (model/losses.py near_cost, the model's
`near_cost_weight`): against a hand computation, zero for readings at or beyond the truth,
off by default, and refused where it means nothing."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest
import torch
import yaml

from model.losses import MaskedCells, bins_from_distance, near_cost, weighted_ce
from model.train.cli import main
from model.train.module import DistanceModel


def test_near_cost_is_the_expected_shortfall_in_bins():
    # one cell, one target, 5 bins; true bin 3 (4-8 m)
    probs = torch.tensor([0.1, 0.2, 0.3, 0.25, 0.15])
    logits = probs.log().view(1, 1, 5)
    got = near_cost(logits, torch.tensor([[3]]))
    # shortfalls 3, 2, 1, 0, 0 bins for predicted bins 0..4
    assert float(got) == pytest.approx(0.1 * 3 + 0.2 * 2 + 0.3 * 1)
    # the same distribution against the nearest bin costs nothing; against the farthest, the mean shortfall
    assert float(near_cost(logits, torch.tensor([[0]]))) == pytest.approx(0.0, abs=1e-7)
    assert float(near_cost(logits, torch.tensor([[4]]))) == pytest.approx(sum(p * (4 - k) for k, p in enumerate(probs.tolist())))


def test_a_reading_farther_than_the_truth_costs_nothing_and_nearer_costs_more_the_nearer():
    true = torch.tensor([[2]])
    sure = torch.full((1, 1, 5), -30.0)
    costs = []
    for k in range(5):
        lg = sure.clone()
        lg[0, 0, k] = 30.0  # all the probability on bin k
        costs.append(float(near_cost(lg, true)))
    assert costs == pytest.approx([2.0, 1.0, 0.0, 0.0, 0.0], abs=1e-6)
    # cross-entropy alone is symmetric here: bins 1 and 3 cost the same; with the term they do not
    ce = [float(weighted_ce(torch.where(torch.arange(5) == k, 3.0, 0.0).view(1, 1, 5), true, torch.ones(5))) for k in (1, 3)]
    assert ce[0] == pytest.approx(ce[1])


def batch(seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    maps = (torch.rand(2, 17, 24, 24, generator=g) < 0.3).to(torch.uint8)
    maps[:, 2:8] = 0
    dist = torch.rand(2, 6, 24, 24, generator=g) * 12
    dist[1, 0, :4] = math.inf
    return {"map": maps, "distance": dist, "mask": torch.rand(2, 24, 24, generator=g) < 0.5}


def test_the_model_adds_the_weighted_term_to_each_cells_cross_entropy():
    torch.manual_seed(0)
    plain = DistanceModel(width=4, log_images=False, channels_last=False)
    costed = DistanceModel(width=4, log_images=False, channels_last=False, near_cost_weight=0.5)
    costed.load_state_dict(plain.state_dict())
    plain.eval(), costed.eval()
    b = batch()
    with torch.no_grad():
        out = plain(b["map"])
        base, with_cost = plain._common_step(b, "train", 0), costed._common_step(b, "train", 0)
    cells = MaskedCells(b["mask"])
    logits, true = cells.take(out), cells.take(bins_from_distance(b["distance"], plain.partition))
    want = cells.mean(weighted_ce(logits, true, plain.weights) + 0.5 * near_cost(logits, true))
    assert float(with_cost) == pytest.approx(float(want), rel=1e-6)
    assert float(base) == pytest.approx(float(cells.mean(weighted_ce(logits, true, plain.weights))), rel=1e-6)
    assert float(with_cost) > float(base)
    # the term has a gradient: a training step on it moves the weights
    costed.train()
    loss = costed._common_step(b, "train", 0)
    loss.backward()
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in costed.parameters())


@pytest.mark.parametrize("bad", [-0.1, float("inf"), float("nan"), "some"])
def test_bad_near_cost_weight_is_refused_naming_it(bad):
    with pytest.raises(ValueError, match="near_cost_weight"):
        DistanceModel(width=4, near_cost_weight=bad)


def test_near_cost_weight_with_regression_is_refused():
    with pytest.raises(ValueError, match="near_cost_weight.*regression"):
        DistanceModel(width=4, near_cost_weight=1.0, regression=True)


def test_the_nearcost_overlay_changes_the_mp3d_run_in_the_loss_and_names_alone(monkeypatch, capsys):
    """mp3d.yaml then mp3d_nearcost.yaml resolves to mp3d.yaml's run with near_cost_weight 1
    and its own run and export folders: the two models differ in the loss alone."""
    repo = Path(__file__).resolve().parents[1]

    def resolved(*configs: str) -> dict:
        monkeypatch.setattr(sys, "argv", ["distnav"])
        with pytest.raises(SystemExit):
            main(args=["fit", *(a for c in configs for a in ("--config", str(repo / c))), "--print_config"])
        return yaml.safe_load(capsys.readouterr().out)

    base = resolved("model/configs/mp3d.yaml")
    cost = resolved("model/configs/mp3d.yaml", "model/configs/mp3d_nearcost.yaml")
    assert base["model"]["near_cost_weight"] == 0.0 and cost["model"]["near_cost_weight"] == 1.0
    assert cost["export_dir"] == "data/exports/mp3d_nearcost" and cost["trainer"]["default_root_dir"] == "data/runs/mp3d_nearcost"
    for cfg in (base, cost):
        cfg["model"].pop("near_cost_weight"), cfg.pop("export_dir"), cfg["trainer"].pop("default_root_dir"), cfg["trainer"].pop("logger")
    assert cost == base
