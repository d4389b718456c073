"""Arbitration of human and machine inputs (Eq. 1)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def blend(q_m: ArrayLike, q_h: ArrayLike, alpha: ArrayLike) -> np.ndarray:
    """Eq. 1: q_ref = alpha * q_m + (1 - alpha) * q_h.

    ``q_m`` and ``q_h`` are machine and human inputs of any (broadcastable)
    shape, e.g. (3,) positions in m; ``alpha`` is the level of autonomy in
    [0, 1], a scalar or an array broadcastable against them (e.g. (k, 1) for
    k positions of shape (k, 3)). 1 is full autonomy, 0 pure teleoperation.
    Returns the reference, shape of the broadcast.
    """
    q_m = np.asarray(q_m, dtype=float)
    q_h = np.asarray(q_h, dtype=float)
    alpha = np.asarray(alpha, dtype=float)
    # Written as q_h + alpha (q_m - q_h) it would not return q_m exactly at alpha = 1.
    return alpha * q_m + (1.0 - alpha) * q_h
