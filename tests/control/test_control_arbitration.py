"""Eq. 1: the blend of machine and human inputs."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from pegexp.control import blend

Q_M = np.array([0.10, -0.20, 0.30])
Q_H = np.array([-0.05, 0.15, 0.02])

finite = st.floats(-10.0, 10.0, allow_nan=False)


@pytest.mark.parametrize(("alpha", "expected"), [(1.0, Q_M), (0.0, Q_H), (0.5, (Q_M + Q_H) / 2)])
def test_blend_endpoints_and_midpoint(alpha, expected):
    np.testing.assert_array_equal(blend(Q_M, Q_H, alpha), expected)


def test_blend_broadcasts_alpha_per_row():
    q_m = np.tile(Q_M, (3, 1))
    q_h = np.tile(Q_H, (3, 1))
    out = blend(q_m, q_h, np.array([[1.0], [0.0], [0.25]]))
    np.testing.assert_array_equal(out[0], Q_M)
    np.testing.assert_array_equal(out[1], Q_H)
    np.testing.assert_allclose(out[2], 0.25 * Q_M + 0.75 * Q_H)


@given(
    q_m=arrays(float, 3, elements=finite),
    q_h=arrays(float, 3, elements=finite),
    alpha=st.floats(0.0, 1.0),
)
def test_blend_lies_between_the_inputs(q_m, q_h, alpha):
    q_ref = blend(q_m, q_h, alpha)
    lo, hi = np.minimum(q_m, q_h), np.maximum(q_m, q_h)
    assert np.all(q_ref >= lo - 1e-12)
    assert np.all(q_ref <= hi + 1e-12)
    # The reference divides the segment q_h -> q_m in the ratio alpha.
    np.testing.assert_allclose(q_ref - q_h, alpha * (q_m - q_h), atol=1e-12)
