"""The estimate: simulated method of moments on an emulator, with bootstrap intervals.

Simulating a person's N trials costs about N/2 s of CPU, so a fit cannot afford
the hundreds of objective evaluations a direct search would take. Instead:

1. **Design.** The twin is simulated at J candidate profiles, a Latin hypercube
   over the fields' search ranges (:mod:`pegexp.twin.fields`), each candidate on
   all N of the person's trials with common random numbers
   (:mod:`pegexp.twin.simulate`).
2. **Emulator.** Each moment (:class:`pegexp.twin.statistics.Moments`) is a
   quadratic response surface in the fields (scaled to [-1, 1]), fitted by least
   squares over the J candidates; its R² is reported.
3. **Objective.** Q(θ) = Σ_k (m_k - μ_k(θ))² / se_k²: the person's moments m_k,
   the emulated twin's μ_k(θ), se_k the standard error of their difference: the
   bootstrap variance of m_k over the person's trials plus that of the twin's
   moment over the same resamples at the candidate nearest the person (the
   method of simulated moments' 1 + 1/R, with one simulated trial per recorded
   one, measured rather than assumed). Minimised inside the ranges (L-BFGS-B on
   Q's exact gradient: the surfaces are quadratic), started from the best
   candidates and the centre.
4. **Intervals.** A paired bootstrap over the person's trials (resampled within
   each offset, the twin's simulated trials with the same indices): each resample
   refits the emulator and minimises again; the 2.5 and 97.5 percentiles are the
   95 % interval. It takes in the person's trial-to-trial noise and the twin's.
5. **Identification.** A field's profile of Q (the least Q over the other fields
   at each of its values) tells whether the data pin it down: one whose profile
   stays within :data:`IDENTIFIED_DELTA_Q` of the minimum over its whole range is
   reported "not identified by these trials", and the twin keeps the base
   profile's value for it.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence

import numpy as np
from scipy import optimize, stats

from pegexp.twin.fields import FITTABLE

BOOTSTRAPS = 300
BOOTSTRAP_SEED = 24
DESIGN_SEED = 20170529
IDENTIFIED_DELTA_Q = stats.chi2.ppf(0.95, 1)  # 3.84: a 95 % profile interval's height
PROFILE_POINTS = 11
EDGE_SHARE = 0.02
RESOLUTION = 1e-9  # a standard error below this share of its moment is rounding, not noise
# Candidates beyond a quadratic surface's terms: the 70-trial fit of four fields then runs
# 19 x 70 trials, within ten minutes on two cores.
SPARE_CANDIDATES = 3  # an estimate this close to a range's end (share of the range) is at its edge


def design_points(fields: Sequence[str], n: int, seed: int = DESIGN_SEED) -> np.ndarray:
    """(n, F) candidate values: a Latin hypercube over the fields' search ranges (scrambled,
    from ``seed``), so every field takes n evenly spread values."""
    sampler = stats.qmc.LatinHypercube(d=len(fields), seed=np.random.default_rng(seed))
    unit = sampler.random(n)
    lo, hi = bounds(fields)
    return lo + unit * (hi - lo)


def bounds(fields: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    lo = np.array([FITTABLE[f].lo for f in fields])
    hi = np.array([FITTABLE[f].hi for f in fields])
    return lo, hi


def default_design_size(n_fields: int) -> int:
    """Candidates for a full quadratic surface in ``n_fields``: its terms and
    :data:`SPARE_CANDIDATES` more, whose residuals give the surface's R²."""
    return n_terms(n_fields) + SPARE_CANDIDATES


def n_terms(f: int) -> int:
    """Terms of a full quadratic surface in f fields: 1, f linear, f squares, f(f-1)/2
    products."""
    return 1 + 2 * f + f * (f - 1) // 2


def features(z: np.ndarray) -> np.ndarray:
    """(..., terms) the quadratic surface's terms of scaled values z (..., F): 1, z_i, z_i²,
    z_i z_j (i < j)."""
    z = np.asarray(z, dtype=float)
    cols = [np.ones(z.shape[:-1]), *np.moveaxis(z, -1, 0), *np.moveaxis(z**2, -1, 0)]
    for i, j in itertools.combinations(range(z.shape[-1]), 2):
        cols.append(z[..., i] * z[..., j])
    return np.stack(cols, axis=-1)


def feature_jacobian(z: np.ndarray) -> np.ndarray:
    """(F, terms) the derivative of :func:`features` at one point z (F,)."""
    f = len(z)
    jac = np.zeros((f, n_terms(f)))
    for i in range(f):
        jac[i, 1 + i] = 1.0
        jac[i, 1 + f + i] = 2.0 * z[i]
    for col, (i, j) in enumerate(itertools.combinations(range(f), 2), start=1 + 2 * f):
        jac[i, col] = z[j]
        jac[j, col] = z[i]
    return jac


class Emulator:
    """The moments as quadratic surfaces of the scaled fields, fitted over the candidates
    ``z`` (J, F) to their moments ``m`` (J, K) (NaN entries left out per moment)."""

    def __init__(self, z: np.ndarray, m: np.ndarray) -> None:
        phi = features(z)
        self.beta = np.zeros((phi.shape[1], m.shape[1]))
        self.r2 = np.full(m.shape[1], np.nan)
        complete = np.isfinite(m).all(axis=0)
        if complete.any():  # the moments known at every candidate: one solve for them all
            self.beta[:, complete] = np.linalg.lstsq(phi, m[:, complete], rcond=None)[0]
        for k in np.flatnonzero(~complete):
            ok = np.isfinite(m[:, k])
            if ok.sum() < phi.shape[1]:
                self.beta[:, k] = np.nan
                continue
            self.beta[:, k] = np.linalg.lstsq(phi[ok], m[ok, k], rcond=None)[0]
        for k in range(m.shape[1]):
            ok = np.isfinite(m[:, k])
            if not np.isfinite(self.beta[:, k]).all():
                continue
            residual = m[ok, k] - phi[ok] @ self.beta[:, k]
            total = m[ok, k] - m[ok, k].mean()
            ss = float(total @ total)
            self.r2[k] = 1.0 - float(residual @ residual) / ss if ss > 0 else math.nan

    def __call__(self, z: np.ndarray) -> np.ndarray:
        return features(z) @ self.beta


class Objective:
    """Q(z) = sum_k w_k (target_k - emulated_k(z))^2 over the usable moments, with its
    gradient (the surfaces are quadratic, so Q is a polynomial)."""

    def __init__(self, emulator: Emulator, target: np.ndarray, weights: np.ndarray) -> None:
        self.use = np.isfinite(target) & np.isfinite(emulator.beta).all(axis=0) & (weights > 0)
        self.beta = emulator.beta[:, self.use]
        self.target = target[self.use]
        self.weights = weights[self.use]

    def __call__(self, z: np.ndarray) -> float:
        d = self.target - features(z) @ self.beta
        return float(np.sum(self.weights * d * d))

    def value_and_gradient(self, z: np.ndarray) -> tuple[float, np.ndarray]:
        d = self.target - features(z) @ self.beta
        grad = -2.0 * feature_jacobian(z) @ self.beta @ (self.weights * d)
        return float(np.sum(self.weights * d * d)), grad


def minimise(q: Objective, starts: np.ndarray, fixed: dict[int, float] | None = None):
    """The least Q inside [-1, 1]^F from each start (L-BFGS-B on Q's exact gradient); the
    fields in ``fixed`` (index -> scaled value) held: (z, Q)."""
    f = starts.shape[1]
    fixed = fixed or {}
    box = [(v, v) if i in fixed else (-1.0, 1.0) for i, v in ((i, fixed.get(i)) for i in range(f))]
    best_z, best_q = starts[0], math.inf
    for z0 in starts:
        z0 = np.array(z0, dtype=float)
        for i, v in fixed.items():
            z0[i] = v
        res = optimize.minimize(q.value_and_gradient, z0, jac=True, method="L-BFGS-B", bounds=box)
        if res.fun < best_q:
            best_z, best_q = np.clip(res.x, -1.0, 1.0), float(res.fun)
    return best_z, best_q


@dataclasses.dataclass(frozen=True)
class Estimate:
    fields: tuple[str, ...]
    candidates: np.ndarray  # (J, F) the design, in the fields' units
    value: np.ndarray  # (F,) the estimate
    interval: np.ndarray  # (F, 2) its 95 % bootstrap interval
    identified: np.ndarray  # (F,) bool: the profile of Q rises above IDENTIFIED_DELTA_Q
    at_edge: np.ndarray  # (F,) bool: the estimate sits at a range's end
    profile_rise: np.ndarray  # (F,) the largest rise of Q's profile over the range
    q_min: float  # the objective at the optimum (emulated)
    names: tuple[str, ...]  # the moments
    target: np.ndarray  # (K,) the person's moments
    se: np.ndarray  # (K,) the standard errors of person minus twin
    emulated: np.ndarray  # (K,) the twin's moments at the estimate (emulated)
    r2: np.ndarray  # (K,) the emulator's R² per moment
    used: np.ndarray  # (K,) bool: the moment entered the objective
    boots: np.ndarray  # (B, F) the bootstrap estimates
    degrees_of_freedom: int  # moments used minus fields
    sensitivity: np.ndarray  # (F, K) each moment's change over a field's range, in its se

    def identifying(self, field: int, top: int = 3) -> list[tuple[str, float]]:
        """The moments that move most with field ``field`` over its range: (name, shift in
        standard errors), largest first."""
        shift = np.where(self.used, self.sensitivity[field], 0.0)
        order = np.argsort(-shift)[:top]
        return [(self.names[k], float(shift[k])) for k in order if shift[k] > 0]


def _scale(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return 2.0 * (x - lo) / (hi - lo) - 1.0


def _unscale(z: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return lo + (np.asarray(z) + 1.0) * 0.5 * (hi - lo)


def success_variance_floor(rate: float, n: int) -> float:
    """The least variance of a success rate over n trials: a rate of 0 or 1 has no bootstrap
    spread, so its binomial variance with the rate pulled off the edge (Agresti-Coull's
    (s + 1) / (n + 2))."""
    pulled = (rate * n + 1.0) / (n + 2.0)
    return pulled * (1.0 - pulled) / n


def stratified_resamples(offsets: np.ndarray, n_boot: int, seed: int) -> np.ndarray:
    """(n_boot, n) trial indices, each resample drawn with replacement within each offset;
    from all the trials at once when an offset has a single trial (within it a resample
    could only repeat it, and would say nothing of the noise)."""
    rng = np.random.default_rng(seed)
    out = np.empty((n_boot, len(offsets)), dtype=int)
    levels = sorted(set(offsets.tolist()))
    if min(int(np.sum(offsets == x)) for x in levels) < 2:
        return rng.choice(len(offsets), size=(n_boot, len(offsets)), replace=True)
    for x in levels:
        where = np.flatnonzero(offsets == x)
        out[:, where] = rng.choice(where, size=(n_boot, len(where)), replace=True)
    return out


def estimate(
    fields: Sequence[str],
    candidates: np.ndarray,
    person_moments,
    twin_moments: Sequence,
    success_moment: int,
    n_boot: int = BOOTSTRAPS,
    seed: int = BOOTSTRAP_SEED,
) -> Estimate:
    """The fit (module docstring). ``person_moments``: the person's
    :class:`~pegexp.twin.statistics.Moments`; ``twin_moments``: the twin's, one per candidate
    (the same trials, in the same order); ``success_moment``: the success rate's index."""
    fields = tuple(fields)
    lo, hi = bounds(fields)
    z = _scale(np.asarray(candidates, dtype=float), lo, hi)
    n = len(person_moments.offsets_mm)
    target = person_moments.of_all()
    resamples = stratified_resamples(person_moments.offsets_mm, n_boot, seed)
    person_boot = person_moments(resamples)  # (B, K)
    twin_boot = np.stack([m(resamples) for m in twin_moments])  # (J, B, K)
    twin_all = np.stack([m.of_all() for m in twin_moments])  # (J, K)
    # The standard error of person minus twin: each one's bootstrap variance, the twin's at
    # the candidate nearest the person (its trials are as noisy as the twin's near the fit).
    emulator = Emulator(z, twin_all)
    person_var = np.nanvar(person_boot, axis=0, ddof=1)
    rough = np.nansum((twin_all - target) ** 2 / np.where(person_var > 0, person_var, np.inf), 1)
    nearest = int(np.argmin(rough))
    twin_var = np.nanvar(twin_boot[nearest], axis=0, ddof=1)
    for rate, var in (
        (target[success_moment], person_var),
        (twin_all[nearest, success_moment], twin_var),
    ):
        var[success_moment] = max(var[success_moment], success_variance_floor(rate, n))
    se = np.sqrt(person_var + twin_var)
    # A moment whose resamples all agree (one trial at its offset) says nothing of its noise:
    # it is left out rather than weighted by a rounding error.
    informative = np.isfinite(se) & (se > RESOLUTION * np.maximum(1.0, np.abs(target)))
    weights = np.where(informative, 1.0 / np.where(informative, se, 1.0) ** 2, 0.0)
    q = Objective(emulator, target, weights)
    used = q.use
    order = np.argsort([q(zj) for zj in z])
    starts = np.vstack([z[order[:3]], np.zeros((1, len(fields)))])
    z_hat, q_hat = minimise(q, starts)
    boots = np.empty((n_boot, len(fields)))
    for b in range(n_boot):
        qb = Objective(Emulator(z, twin_boot[:, b, :]), person_boot[b], weights)
        zb, _ = minimise(qb, np.vstack([z_hat, z[order[:1]]]))
        boots[b] = zb
    values = _unscale(z_hat, lo, hi)
    boot_values = _unscale(boots, lo, hi)
    interval = np.percentile(boot_values, [2.5, 97.5], axis=0).T
    rise = np.array([_profile_rise(q, z_hat, i) for i in range(len(fields))]) - q_hat
    sensitivity = np.empty((len(fields), len(target)))
    for i in range(len(fields)):
        low, high = z_hat.copy(), z_hat.copy()
        low[i], high[i] = -1.0, 1.0
        with np.errstate(divide="ignore", invalid="ignore"):
            sensitivity[i] = np.abs(emulator(high) - emulator(low)) / se
    return Estimate(
        fields=fields,
        candidates=np.asarray(candidates, dtype=float),
        value=values,
        interval=interval,
        identified=rise >= IDENTIFIED_DELTA_Q,
        at_edge=np.abs(z_hat) >= 1.0 - 2 * EDGE_SHARE,
        profile_rise=rise,
        q_min=q_hat,
        names=tuple(person_moments.names),
        target=target,
        se=se,
        emulated=emulator(z_hat),
        r2=emulator.r2,
        used=used,
        boots=boot_values,
        degrees_of_freedom=int(used.sum()) - len(fields),
        sensitivity=sensitivity,
    )


def _profile_rise(q: Objective, z_hat: np.ndarray, i: int) -> float:
    """The largest, over field i's range, of the least Q over the other fields."""
    return max(
        minimise(q, z_hat[None, :], fixed={i: value})[1]
        for value in np.linspace(-1.0, 1.0, PROFILE_POINTS)
    )
