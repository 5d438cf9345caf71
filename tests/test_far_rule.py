"""The "far" rule of a bin prediction (issue 20): the last bin the most likely one (the
default), or its probability at least NavigatorConfig.far_min_prob; hand-made logits."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from datagen.world.bins import DEFAULT_PARTITION_M
from navigator.agent.config import NavigatorConfig
from navigator.agent.distance import Prediction
from navigator.eval.records import comparable, differences


def _logits(probs_per_cell: list[list[float]]) -> torch.Tensor:
    """(1 target, n_b, 1, n_cells) logits whose softmax over bins is the given rows."""
    p = torch.tensor(probs_per_cell, dtype=torch.float32).T  # (n_b, n_cells)
    return torch.log(p)[None, :, None, :]


CELLS = [
    [0.45, 0.05, 0.05, 0.05, 0.40],  # near is the most likely, but 0.40 on "8 m and more"
    [0.16, 0.16, 0.16, 0.17, 0.35],  # far is the most likely, at 0.35
    [0.05, 0.05, 0.05, 0.05, 0.80],  # plainly far
    [0.90, 0.04, 0.03, 0.02, 0.01],  # plainly near
]


@pytest.mark.parametrize("far_min_prob, expect", [
    (None, [False, True, True, False]),  # argmax
    (0.3, [True, True, True, False]),
    (0.5, [False, False, True, False]),
    (1.0, [False, False, False, False]),
])
def test_far_by_argmax_or_by_the_last_bins_probability(far_min_prob, expect):
    mids = torch.tensor([0.5, 1.5, 3.0, 6.0, 10.0]).view(1, -1, 1, 1)
    pred = Prediction(DEFAULT_PARTITION_M, logits=_logits(CELLS), mids=mids, far_min_prob=far_min_prob)
    assert pred.target_far(0)[0].tolist() == expect
    fresh = Prediction(DEFAULT_PARTITION_M, logits=_logits(CELLS), mids=mids, far_min_prob=far_min_prob)
    assert fresh.far[0, 0].tolist() == expect  # all targets at once: the same
    # the value does not change with the rule
    assert np.allclose(pred.target_value_m(0), Prediction(DEFAULT_PARTITION_M, logits=_logits(CELLS), mids=mids).target_value_m(0))


def test_a_prediction_of_metres_keeps_the_bin_rule():
    value = np.array([[[0.5, 9.0, math.inf]]], np.float32)
    pred = Prediction(DEFAULT_PARTITION_M, value_m=value, far_min_prob=0.3)
    assert pred.far_min_prob is None and pred.target_far(0).tolist() == [[False, True, True]]


def test_the_setting_is_checked_and_an_unset_one_changes_no_run_identity():
    for bad in (0.0, -0.1, 1.5):
        with pytest.raises(ValueError, match="far_min_prob"):
            NavigatorConfig(far_min_prob=bad)
    old = {"settings": {"methods": ["Ours-CF"], "navigator": {"strategy": "cf"}}}
    unset = {"settings": {"methods": ["Ours-CF"], "navigator": {"strategy": "cf", "far_min_prob": None}}}
    set_ = {"settings": {"methods": ["Ours-CF"], "navigator": {"strategy": "cf", "far_min_prob": 0.3}}}
    assert differences(comparable(old), comparable(unset)) == []
    assert differences(comparable(old), comparable(set_)) != []


def test_the_evaluator_passes_the_setting_to_its_model(tmp_path):
    from model.export import ExportConfig, save_export
    from model.network import DistanceUNet, UNetConfig
    from navigator.eval.runner import _model

    torch.manual_seed(0)
    net = DistanceUNet(UNetConfig(width=4))
    save_export(net.eval(), tmp_path / "tiny", ExportConfig(network=net.config, partition_m=DEFAULT_PARTITION_M))
    plain, strict = _model(str(tmp_path / "tiny"), "expected"), _model(str(tmp_path / "tiny"), "expected", 0.05)
    assert plain.far_min_prob is None and strict.far_min_prob == 0.05 and plain is not strict
    m = np.zeros((17, 240, 240), bool)
    m[1, 100:140, 100:140] = True
    far_plain = plain.predict(m).target_far(0)
    far_strict = strict.predict(m).target_far(0)
    assert (far_strict >= far_plain).all()  # a low threshold only adds far cells


def test_a_partition_with_a_bin_beyond_8_m_reads_8_to_16_m_as_a_direction(tmp_path):
    """[1, 2, 4, 8, 16, inf] (model/configs/mp3d_far16.yaml): "far" is the last bin, 16 m and
    more, so a cell most likely in [8, 16) is a candidate with a value of about 12 m, nearer
    than a cell read 16 m or more (32 m) and farther than one read 4-8 m."""
    from model.export import ExportConfig, save_export
    from model.network import DistanceUNet, UNetConfig
    from navigator.agent.distance import ModelDistance

    part = (1.0, 2.0, 4.0, 8.0, 16.0, math.inf)
    cells = [
        [0.02, 0.02, 0.02, 0.02, 0.90, 0.02],  # 8-16 m
        [0.02, 0.02, 0.02, 0.02, 0.02, 0.90],  # 16 m and more
        [0.02, 0.02, 0.02, 0.90, 0.02, 0.02],  # 4-8 m
    ]
    torch.manual_seed(0)
    net = DistanceUNet(UNetConfig(width=4, num_bins=len(part)))
    save_export(net.eval(), tmp_path / "six", ExportConfig(network=net.config, partition_m=part))
    source = ModelDistance.from_export(tmp_path / "six")
    assert source.partition_m == part
    pred = Prediction(part, logits=_logits(cells), mids=source._mids)
    assert pred.target_far(0)[0].tolist() == [False, True, False]
    value = pred.target_value_m(0)[0]
    assert 6.0 < value[2] < value[0] < value[1]
    assert abs(value[0] - 12.0) < 1.5 and value[1] > 28.0
