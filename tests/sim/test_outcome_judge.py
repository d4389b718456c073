"""The outcome judge on hand-made contact points (PyBullet getContactPoints tuples)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pegexp.sim.config import GeometryConfig, OutcomeConfig
from pegexp.sim.outcome import FORCE_TIME_CONSTANT_S, OutcomeJudge

HOLE_M = np.array([0.4, 0.0, 0.0])
STEP_S = 1e-3
GEOMETRY = GeometryConfig()
BORE_M = GEOMETRY.hole_diameter_mm / 2000
OPENING_M = BORE_M + GEOMETRY.chamfer_width_mm / 1000
CFG = OutcomeConfig(time_limit_s=2.0, blocked_time_s=0.5, collision_force_n=20.0)
ABOVE = HOLE_M + [0.0, 0.0, 0.05]  # a tip in free air over the hole
FACE = HOLE_M + [OPENING_M + 0.01, 0.0, 0.0]  # on the top face, outside the opening
CHAMFER = HOLE_M + [BORE_M + 0.5 * (OPENING_M - BORE_M), 0.0, -0.002]
MOVING = (0.05, 0.0, 0.0)  # a tip velocity, m/s
STILL = (0.0, 0.0, 0.0)


def contact(position_on_b, normal_force_n: float, distance_m: float = 0.0) -> tuple:
    """A getContactPoints tuple: 6 = position on B, 8 = distance, 9 = normal force."""
    return (0, 0, 1, 6, -1, tuple(position_on_b), tuple(position_on_b), (0.0, 0.0, 1.0),
            distance_m, normal_force_n, 0.0, (1.0, 0.0, 0.0), 0.0, (0.0, 1.0, 0.0))  # fmt: skip


def judge() -> OutcomeJudge:
    return OutcomeJudge(CFG, GEOMETRY, HOLE_M)


def run(j: OutcomeJudge, steps: int, tip, velocity, points, start_step: int = 1):
    """Feed ``steps`` identical physics steps: (outcome, time) once decided, else (None, nan)."""
    for k in range(start_step, start_step + steps):
        outcome = j.update(k * STEP_S, np.asarray(tip, dtype=float), velocity, points)
        if outcome is not None:
            return outcome, j.time_s
    return None, math.nan


@pytest.mark.parametrize(
    ("lateral_m", "depth_below_m", "expected"),
    [
        (0.0, CFG.insertion_depth_mm / 1000 + 1e-4, "inserted"),
        (0.9 * BORE_M, CFG.insertion_depth_mm / 1000 + 1e-4, "inserted"),
        (0.0, CFG.insertion_depth_mm / 1000 - 1e-4, None),  # in the bore, not deep enough
        (1.1 * BORE_M, CFG.insertion_depth_mm / 1000 + 1e-3, None),  # deep, but beside the bore
        (OPENING_M + 0.01, 0.0, None),
    ],
)
def test_inserted_needs_bore_and_depth(lateral_m, depth_below_m, expected):
    tip = HOLE_M + [0.0, lateral_m, -depth_below_m]
    outcome, _ = run(judge(), 10, tip, MOVING, [])
    assert outcome == expected


def test_sustained_face_force_collides_after_filter_rise():
    force = 1.5 * CFG.collision_force_n
    outcome, t = run(judge(), 200, ABOVE, MOVING, [contact(FACE, force)])
    assert outcome == "collision"
    # First-order rise to the threshold: t = -tau ln(1 - threshold / force).
    rise_s = -FORCE_TIME_CONSTANT_S * math.log(1 - CFG.collision_force_n / force)
    assert t == pytest.approx(rise_s, abs=1.5 * STEP_S)


@pytest.mark.parametrize("spike_factor", [2.0, 5.0])
def test_one_step_force_spike_does_not_collide(spike_factor):
    j = judge()
    spike = [contact(FACE, spike_factor * CFG.collision_force_n)]
    assert j.update(STEP_S, ABOVE, MOVING, spike) is None
    assert j.peak_force_n < CFG.collision_force_n
    assert run(j, 100, ABOVE, MOVING, [], start_step=2)[0] is None


def test_force_in_chamfer_is_not_a_collision():
    points = [contact(CHAMFER, 3.0 * CFG.collision_force_n)]
    outcome, _ = run(judge(), 200, ABOVE, MOVING, points)
    assert outcome is None


def test_resting_on_face_is_blocked_after_blocked_time():
    points = [contact(FACE, 0.1 * CFG.collision_force_n)]
    outcome, t = run(judge(), round(2 * CFG.blocked_time_s / STEP_S), FACE, STILL, points)
    assert outcome == "collision"
    assert t == pytest.approx(STEP_S + CFG.blocked_time_s, abs=1.5 * STEP_S)


def test_resting_on_face_only_times_out_when_an_operator_could_lift_it():
    points = [contact(FACE, 0.1 * CFG.collision_force_n)]
    j = OutcomeJudge(CFG, GEOMETRY, HOLE_M, stop_when_blocked=False)
    outcome, t = run(j, round(2 * CFG.time_limit_s / STEP_S), FACE, 0.0, points)
    assert outcome == "timeout"
    assert t == pytest.approx(CFG.time_limit_s, abs=1.5 * STEP_S)


def test_moving_on_face_is_not_blocked():
    points = [contact(FACE, 0.1 * CFG.collision_force_n)]
    steps = round(0.9 * CFG.time_limit_s / STEP_S)
    assert run(judge(), steps, FACE, MOVING, points)[0] is None


def test_timeout_at_time_limit_and_outcome_sticks():
    j = judge()
    outcome, t = run(j, round(2 * CFG.time_limit_s / STEP_S), ABOVE, MOVING, [])
    assert outcome == "timeout"
    assert t == pytest.approx(CFG.time_limit_s, abs=1.5 * STEP_S)
    deep = HOLE_M - [0.0, 0.0, 0.02]
    assert j.update(t + STEP_S, deep, STILL, []) == "timeout"


def test_penetration_recorded_from_contact_distance():
    j = judge()
    j.update(STEP_S, ABOVE, MOVING, [contact(CHAMFER, 1.0, distance_m=-3e-4)])
    j.update(2 * STEP_S, ABOVE, MOVING, [contact(CHAMFER, 1.0, distance_m=-1e-4)])
    assert j.max_penetration_m == pytest.approx(3e-4)


def test_without_a_force_limit_pressing_while_moving_is_no_failure():
    """The paper's default: only insertion counts; a sliding, pressing peg is still in play."""
    cfg = dataclasses.replace(CFG, collision_force_n=0.0)
    j = OutcomeJudge(cfg, GEOMETRY, HOLE_M)
    outcome, _ = run(j, 200, ABOVE, MOVING, [contact(FACE, 100.0)])
    assert outcome is None
    assert j.peak_force_n > 90.0
