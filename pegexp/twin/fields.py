"""The profile fields a fit can estimate: each one's search range and the statistics that
carry its information (:mod:`pegexp.twin.statistics`).

A field is fittable when some statistic of a trial moves with it by more than the
noise of a few dozen trials; the statistics named here are those that moved most in
the sensitivity runs of ``docs/fit.md`` (each field stepped across its range, every
other at the expert's value, 70 paired trials). Any other profile field is refused
by name before anything runs: the trials hold nothing that would pin it down.

The search ranges span what people do (the sources are the profile's own,
:class:`pegexp.operator.config.ProfileConfig`), wide enough that a fit is not
steered by them: an estimate at a range's edge is said so in ``fit.md``.
"""

from __future__ import annotations

import dataclasses

from pegexp.errors import PegexpError
from pegexp.operator.config import ProfileConfig


@dataclasses.dataclass(frozen=True)
class Fittable:
    lo: float
    hi: float
    meaning: str


FITTABLE: dict[str, Fittable] = {
    "visual_delay_s": Fittable(
        0.12,
        0.45,
        "visual reaction delay (simple reaction 0.15-0.3 s; older or tired people slower)",
    ),
    "fitts_b_s_per_bit": Fittable(
        0.05,
        0.25,
        "Fitts' slope of the corrective movements (pointing: 0.1-0.15 s/bit)",
    ),
    "motor_noise_fraction": Fittable(
        0.02,
        0.18,
        "endpoint scatter per unit movement (Harris & Wolpert: a few to 15 %)",
    ),
    "force_compensation": Fittable(
        0.3,
        0.9,
        "share of the felt guidance force pushed against when in charge",
    ),
}
DEFAULT_FIELDS = tuple(FITTABLE)


class FieldError(PegexpError, ValueError):
    """A field a fit cannot estimate; one line."""


def check_fields(fields: tuple[str, ...]) -> tuple[str, ...]:
    """The fields in the order given, each fittable, none twice; else FieldError."""
    if not fields:
        raise FieldError("--fields: give at least one profile field")
    profile = {f.name for f in dataclasses.fields(ProfileConfig)}
    seen = set()
    for name in fields:
        if name in seen:
            raise FieldError(f"--fields: {name!r} given twice")
        seen.add(name)
        if name not in profile:
            raise FieldError(
                f"--fields: {name!r} is not a profile field (fittable: {', '.join(FITTABLE)})"
            )
        if name not in FITTABLE:
            raise FieldError(
                f"--fields: {name!r} cannot be identified from a person's trials (no statistic "
                f"of them moves with it beyond their noise); fittable: {', '.join(FITTABLE)}"
            )
    return fields
