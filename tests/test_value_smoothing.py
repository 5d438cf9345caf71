"""Smoothing the goal's predicted distance before the argmin (NavigatorConfig.value_smoothing_m)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navigator.agent.config import NavigatorConfig
from navigator.agent.distance import smooth_value
from navigator.agent.strategies import select_goal


def test_a_constant_map_stays_constant_and_inf_does_not_spread():
    v = np.full((40, 40), 3.0, np.float32)
    v[:, 30:] = np.inf  # unreachable, as the oracle's
    s = smooth_value(v, 4.0)
    assert np.allclose(s[:, :30], 3.0, atol=1e-5)  # a mean of finite values only
    assert np.isinf(s[:, 30 + 4 * 4:]).all()  # beyond the kernel's reach: still inf
    assert np.isfinite(s[:, 30:34]).all()  # next to finite cells: their mean


def test_a_gaussian_weighted_mean_by_hand():
    v = np.zeros((21, 21), np.float32)
    v[10, 10] = 1.0
    sigma = 2.0
    s = smooth_value(v, sigma)
    r = np.arange(-10, 11)
    g = np.exp(-(r[:, None] ** 2 + r[None, :] ** 2) / (2 * sigma**2))
    # one cell's value spread as the Gaussian weight of its offset, over the kernel's sum
    # (OpenCV's float kernel reaches 4 sigma: 17 taps), the normaliser 1 inside the map
    gk = g[10 - 8:10 + 9, 10 - 8:10 + 9]
    assert s[10, 10] == pytest.approx(float(gk[8, 8] / gk.sum()), rel=1e-3)
    assert s[10, 12] == pytest.approx(float(gk[8, 10] / gk.sum()), rel=1e-3)


def test_smoothing_picks_a_low_region_over_one_low_cell():
    """One noisy cell at 0.5 m among 6 m cells against a 1 x 1 m basin at 2 m (20 x 20
    cells of 5 cm): the argmin takes the spike without smoothing and the basin's centre
    with it."""
    v = np.full((80, 80), 6.0, np.float32)
    v[10, 10] = 0.5
    v[40:60, 40:60] = 2.0
    far = np.zeros(v.shape, bool)
    cand = np.ones(v.shape, bool)
    reach = np.ones(v.shape, np.float32)
    assert select_goal("cf", v, far, cand, reach, tie_m=0.0).rc == (10, 10)
    rc = select_goal("cf", smooth_value(v, 0.5 / 0.05), far, cand, reach, tie_m=0.0).rc
    assert 45 <= rc[0] <= 54 and 45 <= rc[1] <= 54


@pytest.mark.parametrize("bad", [-0.1, math.inf, math.nan])
def test_value_smoothing_must_be_finite_and_not_negative(bad):
    with pytest.raises(ValueError, match="value_smoothing_m"):
        NavigatorConfig(value_smoothing_m=bad)
