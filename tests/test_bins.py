"""Distance bins (datagen/world/bins.py): edges, partitions, weights, midpoints."""

from __future__ import annotations

import math

import numpy as np
import pytest

from datagen.world.bins import (
    DEFAULT_PARTITION_M,
    PAPER_PARTITIONS_M,
    bin_midpoints_m,
    class_weights,
    distance_to_bins,
    validate_partition,
)

INF = math.inf


def reference_bin(d: float, partition) -> int:
    """Bin i holds [edge[i-1], edge[i]), the last one [edge[-2], inf] (inf included)."""
    lower = 0.0
    for i, hi in enumerate(partition):
        if lower <= d < hi:
            return i
        lower = hi
    return len(partition) - 1  # d == inf


def test_default_partition_is_the_papers():
    assert DEFAULT_PARTITION_M == (1.0, 2.0, 4.0, 8.0, INF)
    assert PAPER_PARTITIONS_M[0] == DEFAULT_PARTITION_M
    assert len(PAPER_PARTITIONS_M) == 5


def test_default_bins_at_the_edges():
    d = np.array([0.0, 0.99, 1.0, 1.99, 2.0, 3.999, 4.0, 7.99, 8.0, 100.0, INF])
    expected = [0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 4]
    out = distance_to_bins(d)
    assert out.dtype == np.uint8
    np.testing.assert_array_equal(out, expected)
    np.testing.assert_array_equal(distance_to_bins(d, DEFAULT_PARTITION_M), expected)


def test_bins_keep_the_shape_and_accept_float32_maps():
    d = np.array([[0.5, INF], [1.5, 9.0]], dtype=np.float32)
    out = distance_to_bins(d)
    assert out.shape == (2, 2) and out.dtype == np.uint8
    np.testing.assert_array_equal(out, [[0, 4], [1, 4]])
    assert distance_to_bins(np.float32(1.0)) == 1  # a scalar
    assert distance_to_bins(np.zeros((0, 3))).shape == (0, 3)


@pytest.mark.parametrize("partition", PAPER_PARTITIONS_M)
def test_every_paper_partition(partition):
    assert validate_partition(partition) == tuple(float(e) for e in partition)
    finite = [e for e in partition if math.isfinite(e)]
    probes = [0.0, INF, 1e-6, 1e6]
    for e in finite:
        probes += [e, np.nextafter(e, 0.0), e + 1e-6, e - 1e-6]
    rng = np.random.default_rng(len(partition))
    probes += list(rng.uniform(0, 2 * finite[-1], 200))
    d = np.asarray(probes, dtype=np.float64)
    out = distance_to_bins(d, partition)
    np.testing.assert_array_equal(out, [reference_bin(x, partition) for x in d])
    assert out.min() == 0 and out.max() == len(partition) - 1
    assert distance_to_bins(np.array([INF]), partition)[0] == len(partition) - 1
    # monotone in the distance
    order = np.argsort(d, kind="stable")
    assert (np.diff(out[order].astype(int)) >= 0).all()


def test_partition_given_as_list_or_array():
    d = np.array([0.5, 2.5, 13.0])
    np.testing.assert_array_equal(distance_to_bins(d, [2, 4, 8, 12, INF]), [0, 1, 4])
    np.testing.assert_array_equal(distance_to_bins(d, np.array([2.0, 4.0, 8.0, 12.0, INF])), [0, 1, 4])


@pytest.mark.parametrize(
    "partition",
    [
        (1.0, 2.0, 4.0, 8.0),       # no infinite last edge
        (1.0, 2.0, 4.0, 8.0, 16.0),
        (2.0, 1.0, INF),            # decreasing
        (1.0, 4.0, 2.0, INF),
        (1.0, 1.0, INF),            # not strictly increasing
        (0.0, 1.0, INF),            # a zero edge
        (-1.0, 1.0, INF),           # a negative edge
        (1.0, INF, INF),            # infinite before the last
        (1.0, 2.0, -INF),           # ends with -inf
        (math.nan, 1.0, INF),       # NaN edge
        (1.0, math.nan),
        (INF,),                     # a single bin
        (),
    ],
)
def test_invalid_partitions_raise(partition):
    with pytest.raises(ValueError):
        validate_partition(partition)
    with pytest.raises(ValueError):
        distance_to_bins(np.array([0.5, 3.0]), partition)
    with pytest.raises(ValueError):
        bin_midpoints_m(partition)


@pytest.mark.parametrize("bad", [[0.5, math.nan], [math.nan], [-0.01, 1.0], [-INF], [[1.0, -2.0], [0.0, 0.0]]])
def test_nan_and_negative_distances_raise(bad):
    with pytest.raises(ValueError):
        distance_to_bins(np.array(bad))


def test_class_weights():
    np.testing.assert_allclose(class_weights(5), [5, 4, 3, 2, 1])
    np.testing.assert_allclose(class_weights(2), [5, 1])
    np.testing.assert_allclose(class_weights(3), [5, 3, 1])
    np.testing.assert_allclose(class_weights(4), [5, 5 - 4 / 3, 5 - 8 / 3, 1])
    for n in range(2, 12):
        w = class_weights(n)
        assert len(w) == n and w[0] == pytest.approx(5) and w[-1] == pytest.approx(1)
        np.testing.assert_allclose(np.diff(w), -4.0 / (n - 1))  # linear, nearest bin heaviest
    for n in (1, 0, -3):
        with pytest.raises(ValueError):
            class_weights(n)


def test_class_weights_match_each_paper_partition():
    for partition in PAPER_PARTITIONS_M:
        w = class_weights(len(partition))
        assert w[0] == 5 and w[-1] == 1


def test_bin_midpoints():
    np.testing.assert_allclose(bin_midpoints_m(), [0.5, 1.5, 3.0, 6.0, 16.0])
    np.testing.assert_allclose(bin_midpoints_m(last_bin_m=30.0), [0.5, 1.5, 3.0, 6.0, 30.0])
    np.testing.assert_allclose(bin_midpoints_m((2.0, 4.0, 8.0, 12.0, INF)), [1.0, 3.0, 6.0, 10.0, 24.0])
    np.testing.assert_allclose(bin_midpoints_m((1.0, INF)), [0.5, 2.0])
    np.testing.assert_allclose(bin_midpoints_m((1.0, 2.0, INF)), [0.5, 1.5, 4.0])


@pytest.mark.parametrize("partition", PAPER_PARTITIONS_M)
def test_each_midpoint_falls_in_its_own_bin(partition):
    mids = bin_midpoints_m(partition)
    assert len(mids) == len(partition) and np.isfinite(mids).all()
    np.testing.assert_array_equal(distance_to_bins(mids, partition), np.arange(len(partition)))
    assert (np.diff(mids) > 0).all()
