"""The estimator on moments whose dependence on the fields is known: it recovers the
values, its intervals cover them, and a field nothing depends on is said unidentified."""

from __future__ import annotations

import numpy as np
import pytest

from pegexp.twin import estimate as est
from pegexp.twin.fields import FITTABLE


def test_the_emulator_reproduces_a_quadratic_surface_exactly():
    rng = np.random.default_rng(0)
    z = rng.uniform(-1, 1, (20, 3))
    beta = rng.normal(size=(est.n_terms(3), 2))
    m = est.features(z) @ beta
    emulator = est.Emulator(z, m)
    probe = rng.uniform(-1, 1, (5, 3))
    np.testing.assert_allclose(emulator(probe), est.features(probe) @ beta, atol=1e-9)
    np.testing.assert_allclose(emulator.r2, 1.0)


def test_the_objective_gradient_is_the_derivative_of_the_objective():
    rng = np.random.default_rng(3)
    z = rng.uniform(-1, 1, (15, 2))
    m = np.column_stack([np.sin(z[:, 0]) + z[:, 1] ** 2, z[:, 0] * z[:, 1], z[:, 1]])
    q = est.Objective(est.Emulator(z, m), np.array([0.3, -0.1, 0.2]), np.array([2.0, 5.0, 1.0]))
    at = np.array([0.2, -0.4])
    value, grad = q.value_and_gradient(at)
    h = 1e-6
    numeric = [(q(at + h * e) - q(at - h * e)) / (2 * h) for e in np.eye(2)]
    assert value == pytest.approx(q(at))
    np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-7)


class _Fake:
    """Moments of n trials that depend on the fields by a known law, plus per-trial noise:
    moment k of a set of trials is the set's mean of (law_k(values) + noise_k)."""

    names = ("a", "b", "success", "c")

    def __init__(self, values: np.ndarray, noise: np.ndarray, offsets: np.ndarray) -> None:
        self.per_trial = self.law(values)[None, :] + noise  # (n, K)
        self.offsets_mm = offsets

    @staticmethod
    def law(v: np.ndarray) -> np.ndarray:
        delay, noise_fraction = v  # visual_delay_s, motor_noise_fraction; nothing else
        return np.array([5 * delay + 20 * noise_fraction, 2 * delay**2, 0.9, 30 * noise_fraction])

    def __call__(self, index: np.ndarray) -> np.ndarray:
        return self.per_trial[np.atleast_2d(index)].mean(axis=1)

    def of_all(self) -> np.ndarray:
        return self.per_trial.mean(axis=0)


FIELDS = ("visual_delay_s", "motor_noise_fraction")


def _fit(truth, fields=FIELDS, n=60, seed=5):
    rng = np.random.default_rng(seed)
    offsets = np.repeat(np.arange(6) * 5.0, n // 6)
    person = _Fake(np.array(truth), rng.normal(0, 0.3, (n, 4)), offsets)
    twin_noise = rng.normal(0, 0.3, (n, 4))  # the twin's own, the same at every candidate
    candidates = est.design_points(fields, est.default_design_size(len(fields)))
    twins = [_Fake(c[:2], twin_noise, offsets) for c in candidates]
    return est.estimate(fields, candidates, person, twins, success_moment=2, n_boot=200)


def test_recovers_known_values_with_intervals_that_cover_them():
    truth = (0.3, 0.1)
    e = _fit(truth)
    assert e.identified.all()
    for i, value in enumerate(truth):
        lo, hi = e.interval[i]
        assert lo <= value <= hi
        assert hi - lo < 0.5 * (FITTABLE[FIELDS[i]].hi - FITTABLE[FIELDS[i]].lo)
    np.testing.assert_allclose(e.value, truth, rtol=0.25)
    # what identifies what: the delay moves a and b, the noise a and c
    assert {name for name, _ in e.identifying(0)} >= {"a"}
    assert "c" in {name for name, _ in e.identifying(1)}


def test_a_field_no_moment_depends_on_is_not_identified():
    fields = (*FIELDS, "force_compensation")  # the law ignores the third field
    rng = np.random.default_rng(5)
    n = 60
    offsets = np.repeat(np.arange(6) * 5.0, n // 6)
    person = _Fake(np.array([0.3, 0.1]), rng.normal(0, 0.3, (n, 4)), offsets)
    twin_noise = rng.normal(0, 0.3, (n, 4))
    candidates = est.design_points(fields, est.default_design_size(3))
    twins = [_Fake(c[:2], twin_noise, offsets) for c in candidates]
    e = est.estimate(fields, candidates, person, twins, success_moment=2, n_boot=100)
    assert list(e.identified) == [True, True, False]
    assert e.profile_rise[2] < est.IDENTIFIED_DELTA_Q


def test_a_resample_keeps_each_offsets_count():
    offsets = np.repeat([0.0, 10.0, 30.0], [3, 5, 2])
    draws = est.stratified_resamples(offsets, 50, seed=1)
    for row in draws:
        np.testing.assert_array_equal(offsets[row], offsets)


def test_a_design_of_one_trial_per_offset_is_resampled_across_offsets():
    offsets = np.array([0.0, 10.0, 20.0, 30.0])
    draws = est.stratified_resamples(offsets, 200, seed=2)
    assert len({tuple(offsets[row]) for row in draws}) > 1  # not the one set every time
