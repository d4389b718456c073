"""Configuration of the synthetic operator (hand, device, perception, profiles)."""

from __future__ import annotations

import dataclasses

from pegexp._config import param


@dataclasses.dataclass(frozen=True)
class OperatorConfig:
    profile: str = param("expert", doc="default profile for conditions that name none")
