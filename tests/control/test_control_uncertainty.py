"""Goal uncertainty: Delta_e sampling and P(E)."""

import numpy as np
import pytest

from pegexp.control import failure_probability, sample_goal_error, true_goal_m

SIGMA_M = 0.010


def test_normal_vertical_error_has_the_given_spread():
    rng = np.random.default_rng(7)
    errors = np.array([sample_goal_error(rng, SIGMA_M, 0.02) for _ in range(4000)])
    np.testing.assert_array_equal(errors[:, 0], 0.02)
    np.testing.assert_array_equal(errors[:, 1], 0.0)
    assert abs(errors[:, 2].mean()) < 4 * SIGMA_M / np.sqrt(4000)
    assert errors[:, 2].std() == pytest.approx(SIGMA_M, rel=0.05)


def test_same_seed_same_error_and_zero_mode_draws_nothing():
    a = sample_goal_error(np.random.default_rng(3), SIGMA_M, 0.01)
    b = sample_goal_error(np.random.default_rng(3), SIGMA_M, 0.01)
    np.testing.assert_array_equal(a, b)
    rng = np.random.default_rng(3)
    np.testing.assert_array_equal(sample_goal_error(rng, SIGMA_M, 0.01, "zero"), [0.01, 0.0, 0.0])
    assert rng.normal() == np.random.default_rng(3).normal()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"sigma_m": 0.0}, "sigma_m"), ({"offset_z": "uniform"}, "offset_z")],
)
def test_bad_arguments_are_refused(kwargs, match):
    args = {"sigma_m": SIGMA_M, "offset_x_m": 0.0} | kwargs
    with pytest.raises(ValueError, match=match):
        sample_goal_error(np.random.default_rng(0), **args)


def test_true_goal_is_nominal_plus_error():
    np.testing.assert_allclose(
        true_goal_m([0.4, 0.0, -0.025], [0.03, 0.0, 0.004]), [0.43, 0, -0.021]
    )


@pytest.mark.parametrize(("d_m", "p"), [(0.0, 0.5), (SIGMA_M, 0.158655), (-SIGMA_M, 0.841345)])
def test_failure_probability_is_the_complementary_cdf(d_m, p):
    assert failure_probability(d_m, SIGMA_M) == pytest.approx(p, abs=1e-6)
