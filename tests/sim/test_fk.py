"""The generated URDF's forward kinematics equals Kinova's DH forward kinematics."""

from __future__ import annotations

import numpy as np
import pytest

from pegexp.sim.robot import JOINT_LIMITS_RAD, dh_forward
from pegexp.sim.world import PEG_LINK, TIP_LINK, Simulator

CONFIGURATIONS = 250


def random_configurations(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 6) joint angles, rad, inside the joint limits (continuous joints: a full turn)."""
    lo = np.array([-np.pi if lim is None else lim[0] for lim in JOINT_LIMITS_RAD])
    hi = np.array([np.pi if lim is None else lim[1] for lim in JOINT_LIMITS_RAD])
    return rng.uniform(lo, hi, size=(n, 6))


@pytest.fixture(scope="module")
def arm(protocol):
    with Simulator(1.0 / protocol.rates.physics_hz) as sim:
        sim.load_arm(protocol.geometry)
        yield sim


@pytest.mark.parametrize(("link", "peg_offset"), [(PEG_LINK, 0.0), (TIP_LINK, 1.0)])
def test_urdf_link_frame_matches_dh(arm, protocol, link, peg_offset):
    """Peg link = DH end-effector frame; tip link = that frame moved the peg length along +z."""
    offset = np.eye(4)
    offset[2, 3] = peg_offset * protocol.geometry.peg_length_mm / 1000
    client, body = arm.client, arm.bodies["arm"]
    position_err, angle_err = [], []
    for theta in random_configurations(np.random.default_rng(20170529), CONFIGURATIONS):
        for i, angle in enumerate(theta):
            client.resetJointState(body, i, float(angle))
        state = client.getLinkState(body, link, computeForwardKinematics=True)
        rotation = np.array(client.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        expected = dh_forward(theta) @ offset
        position_err.append(np.linalg.norm(np.array(state[4]) - expected[:3, 3]))
        cos = (np.trace(expected[:3, :3].T @ rotation) - 1.0) / 2.0
        angle_err.append(np.arccos(np.clip(cos, -1.0, 1.0)))
    assert max(position_err) < 1e-4
    assert max(angle_err) < 1e-3
