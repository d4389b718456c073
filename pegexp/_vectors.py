"""Three floats from a (3,) vector: the 1 kHz loops work on Python floats, not numpy.

Shared by every layer (no imports of the package): the haptic force, the operator's
hand and the trial's effort measures all take arrays or three floats alike.
"""

from __future__ import annotations

import numpy as np


def xyz(v) -> tuple[float, float, float]:
    """(x, y, z) as Python floats from a (3,) array or any sequence of three numbers
    (``tolist`` is cheaper than ``float()`` on numpy scalars)."""
    x, y, z = v.tolist() if type(v) is np.ndarray else v
    return float(x), float(y), float(z)
