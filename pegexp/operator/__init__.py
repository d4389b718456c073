"""The synthetic human operator of the shared condition."""

from __future__ import annotations

import numpy as np

from pegexp.control.trajectory import MachineTrajectory
from pegexp.operator.config import OperatorConfig, ProfileConfig
from pegexp.operator.model import SyntheticOperator

__all__ = ["OperatorConfig", "ProfileConfig", "SyntheticOperator", "make_operator"]


def make_operator(
    cfg: OperatorConfig, profile: str, plan: MachineTrajectory, rng: np.random.Generator
) -> SyntheticOperator:
    """An operator of the named profile ('expert', 'novice') who knows the machine's plan."""
    return SyntheticOperator(cfg.profile_named(profile), cfg.hand, plan, rng)
