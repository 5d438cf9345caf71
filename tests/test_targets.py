"""navigator/agent/targets.py on hand-made arrays: votes (interior rule, once per frame and
cell), trust, the size filter, the straight-line distance to a mask. The goal region is tested on mapped scenes in
tests/test_goal_region.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navigator.agent.targets import add_votes, big_pieces, nearest_cell, nearest_cell_m, plurality, trusted_cells


def test_add_votes_counts_interior_pixels_once_per_cell():
    """A 5 x 5 label patch of category 2 in an unlabelled 8 x 8 frame: only its 3 x 3
    interior votes. Pixels (1, 1) (border) and (3, 3) (interior) and (2, 2) (interior) all
    fall on one map cell; (6, 6) (outside the patch) on another."""
    labels = np.full((8, 8), -1, np.int16)
    labels[1:6, 1:6] = 2
    votes = np.zeros((3, 4, 4), np.uint16)
    band = np.zeros((4, 4), np.uint16)
    pix = np.array([1 * 8 + 1, 3 * 8 + 3, 2 * 8 + 2, 6 * 8 + 6])
    rows, cols = np.array([0, 0, 0, 3]), np.array([1, 1, 1, 2])
    add_votes(votes, band, labels, rows, cols, pix)
    assert band[0, 1] == 1 and band[3, 2] == 1 and band.sum() == 2  # once per frame and cell
    assert votes[2, 0, 1] == 1 and votes.sum() == 1
    # a border pixel alone gives no category vote, but still a band vote
    add_votes(votes, band, labels, np.array([2]), np.array([2]), np.array([1 * 8 + 3]))
    assert band[2, 2] == 1 and votes[:, 2, 2].sum() == 0
    add_votes(votes, band, labels, np.array([], np.int64), np.array([], np.int64), np.array([], np.int64))
    assert band.sum() == 3


def test_trusted_cells_needs_votes_and_a_share():
    votes = np.array([[1, 2, 2, 5]], np.uint16)
    band = np.array([[1, 2, 9, 20]], np.uint16)
    got = trusted_cells(votes, band, min_votes=2, min_fraction=0.25)
    assert got.tolist() == [[False, True, False, True]]  # 2/9 < 0.25; 5/20 = 0.25


def test_big_pieces_keeps_pieces_of_min_cells():
    m = np.zeros((6, 8), bool)
    m[0:2, 0:2] = True  # 4 cells
    m[4, 6] = True  # 1 cell
    m[5, 7] = True  # joined diagonally (8-connected): a piece of 2
    assert big_pieces(m, 4).sum() == 4 and big_pieces(m, 4)[0:2, 0:2].all()
    assert big_pieces(m, 2).sum() == 6
    assert not big_pieces(m, 7).any()  # fewer cells in all than the minimum
    assert not big_pieces(m, 5).any()


def test_nearest_cell_of_a_mask():
    m = np.zeros((10, 10), bool)
    assert nearest_cell(m, (2.5, 2.5)) is None
    m[1, 8] = m[7, 3] = m[7, 4] = True
    assert nearest_cell(m, (6.0, 5.0)) == (7, 4)
    assert nearest_cell(m, (0.0, 9.0)) == (1, 8)
    assert nearest_cell(m, (7.0, 3.5)) == (7, 3)  # a tie: the first in row-major order


def test_nearest_cell_m_against_a_hand_computation():
    mask = np.zeros((20, 30), bool)
    mask[5, 7] = mask[12, 20] = True
    # from (10.5, 16.5): centres (5.5, 7.5) at hypot(5, 9), (12.5, 20.5) at hypot(2, 4)
    assert nearest_cell_m(mask, (10.5, 16.5), 0.05) == pytest.approx(0.05 * math.hypot(2, 4))
    assert nearest_cell_m(mask, (12.5, 20.5), 0.05) == 0.0
    assert nearest_cell_m(np.zeros_like(mask), (1.0, 1.0), 0.05) == math.inf


def test_plurality_keeps_cells_where_no_other_category_has_more_votes():
    votes = np.zeros((4, 5), np.uint16)  # 4 categories, 5 cells
    votes[1] = [2, 2, 5, 0, 3]  # the goal category
    votes[3] = [6, 2, 1, 0, 0]  # e.g. "bed" in 6 frames of the first cell
    votes[0] = [0, 0, 0, 0, 4]
    np.testing.assert_array_equal(plurality(votes, 1), [False, True, True, True, False])
