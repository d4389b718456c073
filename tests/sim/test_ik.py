"""Damped-least-squares IK of the virtual world reaches reachable targets, peg straight down."""

from __future__ import annotations

import numpy as np
import pytest

from pegexp.sim.world import DOWN, HOME_RAD

TARGETS = 100
# Lateral half-width and height range above the goal q_hat_d, m. Above ~0.20 m with x >= +3 cm
# the arm cannot hold the peg vertical (out of reach: 30 random restarts still miss by > 4 mm).
LATERAL_M = 0.05
HEIGHT_M = (0.0, 0.20)


@pytest.fixture(scope="module")
def goal_solution(virtual, goal_nominal_m):
    theta, _ = virtual.solve_ik(goal_nominal_m, HOME_RAD, iterations=200)
    return theta


def targets(goal_m: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    lateral = rng.uniform(-LATERAL_M, LATERAL_M, size=(TARGETS, 2))
    height = rng.uniform(*HEIGHT_M, size=(TARGETS, 1))
    return goal_m + np.hstack([lateral, height])


@pytest.mark.parametrize("seed_from", ["goal", "one_cm_away"])
def test_ik_reaches_targets_with_peg_down(virtual, goal_nominal_m, goal_solution, seed_from):
    """Seeded from the goal's solution, or from one 1 cm away (a 20 Hz step at 0.2 m/s)."""
    rng = np.random.default_rng(7)
    for target in targets(goal_nominal_m, rng):
        seed = goal_solution
        if seed_from == "one_cm_away":
            direction = rng.normal(size=3)
            nearby = target + 0.01 * direction / np.linalg.norm(direction)
            seed, _ = virtual.solve_ik(nearby, goal_solution, iterations=200)
        theta, _ = virtual.solve_ik(target, seed)
        tip, axis = virtual.tip_pose(theta)
        assert np.linalg.norm(tip - target) < 5e-4, target
        assert np.arccos(np.clip(axis @ DOWN, -1.0, 1.0)) < 1e-3, target
