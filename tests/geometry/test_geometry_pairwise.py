"""Robot-to-robot clearance against brute force."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridnav.geometry import pairwise_disc_clearance, swept_pairwise_disc_clearance


def _brute_force(centers, radii):
    runs, m = centers.shape[:2]
    clearance = np.full((runs, m), np.inf)
    other = np.full((runs, m), -1)
    for r in range(runs):
        for i in range(m):
            for j in range(m):
                if i != j:
                    gap = math.dist(centers[r, i], centers[r, j]) - radii[i] - radii[j]
                    if gap < clearance[r, i]:
                        clearance[r, i], other[r, i] = gap, j
    return clearance, other


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 4), st.integers(1, 6), st.integers(0, 2**32 - 1))
def test_pairwise_clearance_matches_brute_force(runs, m, seed):
    rng = np.random.default_rng(seed)
    centers = rng.uniform(-3, 3, (runs, m, 2))
    radii = rng.uniform(0.05, 1.0, m)
    clearance, other = pairwise_disc_clearance(centers, radii)
    want, want_other = _brute_force(centers, radii)
    np.testing.assert_allclose(clearance, want, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(other, want_other)


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 3), st.integers(2, 5), st.integers(0, 2**32 - 1))
def test_swept_pairwise_clearance_matches_dense_sampling(runs, m, seed):
    rng = np.random.default_rng(seed)
    c0 = rng.uniform(-3, 3, (runs, m, 2))
    c1 = c0 + rng.normal(0, 1.5, (runs, m, 2))
    radii = rng.uniform(0.05, 0.5, m)
    swept, _ = swept_pairwise_disc_clearance(c0, c1, radii)
    s = np.linspace(0, 1, 501)
    samples = np.stack(
        [pairwise_disc_clearance(c0 + t * (c1 - c0), radii)[0] for t in s], axis=0
    )
    lowest = samples.min(axis=0)
    # the relative motion covers at most 2 sqrt(2) max|c1 - c0| per step; a sample is at most
    # half a sampling interval from the closest approach
    step = 2 * math.sqrt(2) * np.abs(c1 - c0).max() / 500 / 2
    assert np.all(swept <= lowest + 1e-12)
    assert np.all(lowest - swept <= step + 1e-12)
    start, _ = pairwise_disc_clearance(c0, radii)
    end, _ = pairwise_disc_clearance(c1, radii)
    assert np.all(swept <= np.minimum(start, end) + 1e-12)


def test_swept_pairwise_head_on_pass_through():
    """Two robots swapping places head-on overlap mid-step though both ends are clear."""
    c0 = np.array([[[-1.0, 0.0], [1.0, 0.0]]])
    c1 = np.array([[[1.0, 0.0], [-1.0, 0.0]]])
    radii = np.array([0.2, 0.3])
    swept, other = swept_pairwise_disc_clearance(c0, c1, radii)
    np.testing.assert_allclose(swept, [[-0.5, -0.5]])
    np.testing.assert_array_equal(other, [[1, 0]])
    ends, _ = pairwise_disc_clearance(c0, radii)
    np.testing.assert_allclose(ends, [[1.5, 1.5]])
    # moving together (no relative motion) keeps the start clearance
    same, _ = swept_pairwise_disc_clearance(c0, c0 + 5.0, radii)
    np.testing.assert_allclose(same, [[1.5, 1.5]])


def test_single_robot_has_no_neighbour():
    clearance, other = pairwise_disc_clearance(np.zeros((3, 1, 2)), 0.2)
    assert np.all(np.isinf(clearance)) and np.all(other == -1)
    clearance, other = swept_pairwise_disc_clearance(np.zeros((3, 1, 2)), np.ones((3, 1, 2)), 0.2)
    assert np.all(np.isinf(clearance)) and np.all(other == -1)


def test_bad_pairwise_inputs_raise():
    with pytest.raises(ValueError, match=r"\(R, M, 2\)"):
        pairwise_disc_clearance(np.zeros((3, 2)), 0.1)
    with pytest.raises(ValueError, match="radii"):
        pairwise_disc_clearance(np.zeros((1, 3, 2)), np.ones(2))
    with pytest.raises(ValueError, match="same shape"):
        swept_pairwise_disc_clearance(np.zeros((1, 3, 2)), np.zeros((2, 3, 2)), 0.1)
