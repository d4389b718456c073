"""Goal uncertainty (Sec. II-C, Sec. IV): the error Δ_e = q_d - q̂_d and its failure probability.

The true hole q_d differs from the nominal q̂_d by Δ_e. In the experiment the
lateral part Δ_ex is set per condition (0 to 3σ) and the vertical part is drawn,
Δ_ez ~ N(0, σ²); Δ_ey = 0. P(E), the probability that a tip at signed height d
has met the surface, is :func:`failure_probability` (Eq. 11). Lengths in m.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from pegexp.control.policies import failure_probability

OffsetZ = Literal["normal", "zero"]

__all__ = ["OffsetZ", "failure_probability", "sample_goal_error", "true_goal_m"]


def sample_goal_error(
    rng: np.random.Generator,
    sigma_m: float,
    offset_x_m: float,
    offset_z: OffsetZ = "normal",
) -> np.ndarray:
    """(3,) Δ_e, m: (offset_x_m, 0, Δ_ez) with Δ_ez ~ N(0, sigma_m²) ("normal") or 0 ("zero").

    ``rng`` is the trial's Generator; exactly one normal draw is taken from it for
    "normal" and none for "zero", so the stream stays predictable.
    """
    if not sigma_m > 0.0:
        raise ValueError(f"sigma_m must be positive, got {sigma_m!r}")
    if offset_z == "normal":
        dz = float(rng.normal(0.0, sigma_m))
    elif offset_z == "zero":
        dz = 0.0
    else:
        raise ValueError(f"offset_z must be 'normal' or 'zero', got {offset_z!r}")
    return np.array((float(offset_x_m), 0.0, dz))


def true_goal_m(nominal_goal_m: ArrayLike, goal_error_m: ArrayLike) -> np.ndarray:
    """(3,) q_d = q̂_d + Δ_e, m: where the hole really is (the physical world's truth)."""
    return np.asarray(nominal_goal_m, dtype=float) + np.asarray(goal_error_m, dtype=float)
