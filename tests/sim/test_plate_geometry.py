"""The holed plate as PyBullet sees it: a bore, a 45 deg entry chamfer, a flat top.

Rays are cast at mid-sector angles, where the circumscribed polygon touches the
hole circle. Bullet's ray-versus-convex-hull cast (btSubsimplexConvexCast) stops
once its squared gap is below 1e-4 m^2, so it is mis-placed by up to 1.5 mm, or
even reports hits in free space, within ~1.5 mm of a hull edge (bullet3#1947,
drake#1712; measured here). The ray radii below keep that far from the edges;
the probe test measures the same surfaces everywhere with the narrow phase the
peg's contacts use.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet
import pytest

from pegexp.sim.world import Simulator

RAY_START_M = 0.05  # above the top surface
MARGIN_M = 1e-4  # the plate's collision margin (Simulator.load_plate)
PROBE_RADIUS_M = 5e-4
PROBE_GAP_M = 1e-3


@pytest.fixture(scope="module")
def plate(protocol, hole_nominal_m):
    with Simulator(1.0 / protocol.rates.physics_hz) as sim:
        sim.load_plate(protocol.geometry, hole_nominal_m)
        yield sim


@pytest.fixture(scope="module")
def dims(protocol):
    g = protocol.geometry
    bore = g.hole_diameter_mm / 2000
    return {
        "bore": bore,
        "opening": bore + g.chamfer_width_mm / 1000,
        "slope": math.tan(math.radians(g.chamfer_angle_deg)),
        "sectors": g.hole_sectors,
        "half": g.plate_size_mm / 2000,
    }


def mid_sector_angles(sectors: int) -> list[float]:
    return [2 * math.pi * (k + 0.5) / sectors for k in (0, sectors // 3, sectors - 1)]


def cast_down(sim, hole_m, radius_m, phi):
    """Hit height relative to the top surface, m, or None; a vertical ray at (radius, phi)."""
    start = hole_m + [radius_m * math.cos(phi), radius_m * math.sin(phi), RAY_START_M]
    end = start - [0.0, 0.0, RAY_START_M + 0.1]
    body, _, _, position, _ = sim.client.rayTest(start.tolist(), end.tolist())[0]
    return None if body < 0 else position[2] - hole_m[2]


@pytest.mark.parametrize("fraction", [0.0, 0.3, 0.7])
def test_ray_passes_through_bore(plate, dims, hole_nominal_m, fraction):
    radius = fraction * (dims["bore"] - 1.5e-3)
    for phi in mid_sector_angles(dims["sectors"]):
        assert cast_down(plate, hole_nominal_m, radius, phi) is None


@pytest.mark.parametrize("from_bore_m", [1.0e-3, 2.0e-3, 3.0e-3])
def test_ray_hits_chamfer_at_its_depth(plate, dims, hole_nominal_m, from_bore_m):
    radius = dims["bore"] + from_bore_m
    # The margin pads the 45 deg face by 0.1 mm along its normal: sqrt(2) * 0.1 mm vertically.
    expected = -(dims["opening"] - radius) * dims["slope"] + MARGIN_M * math.sqrt(2)
    for phi in mid_sector_angles(dims["sectors"]):
        assert cast_down(plate, hole_nominal_m, radius, phi) == pytest.approx(expected, abs=5e-5)


@pytest.mark.parametrize("from_opening_m", [2e-3, 0.02, 0.1])
def test_ray_hits_flat_top_at_surface(plate, dims, hole_nominal_m, from_opening_m):
    radius = dims["opening"] + from_opening_m
    for phi in mid_sector_angles(dims["sectors"]):
        assert cast_down(plate, hole_nominal_m, radius, phi) == pytest.approx(0.0, abs=2e-4)


def test_ray_misses_beyond_plate_edge(plate, dims, hole_nominal_m):
    assert cast_down(plate, hole_nominal_m, dims["half"] + 0.01, 0.0) is None


def surface_samples(dims):
    """(name, radius from the axis m, height m, outward normal (r, z)) on the ideal surfaces."""
    bore, opening, slope = dims["bore"], dims["opening"], dims["slope"]
    chamfer_normal = np.array([-slope, 1.0]) / math.hypot(slope, 1.0)
    samples = [("bore wall", bore, -depth, np.array([-1.0, 0.0])) for depth in (0.01, 0.03)]
    for u in (0.1, 0.5, 0.9):  # along the chamfer from the bore to the opening
        r = bore + u * (opening - bore)
        samples.append((f"chamfer {u:.1f}", r, -(opening - r) * slope, chamfer_normal))
    samples += [("top", opening + d, 0.0, np.array([0.0, 1.0])) for d in (2e-3, 0.05)]
    return samples


def test_probe_distances_match_ideal_surfaces(plate, dims, hole_nominal_m):
    """A small sphere held 1 mm off each ideal surface finds it 1 mm (less the margin) away."""
    client = plate.client
    shape = client.createCollisionShape(pybullet.GEOM_SPHERE, radius=PROBE_RADIUS_M)
    probe = client.createMultiBody(baseMass=0, baseCollisionShapeIndex=shape)
    for phi in mid_sector_angles(dims["sectors"]):
        radial = np.array([math.cos(phi), math.sin(phi), 0.0])
        for name, r, z, (n_r, n_z) in surface_samples(dims):
            normal = n_r * radial + n_z * np.array([0.0, 0.0, 1.0])
            on_surface = hole_nominal_m + r * radial + [0.0, 0.0, z]
            centre = on_surface + (PROBE_RADIUS_M + PROBE_GAP_M) * normal
            client.resetBasePositionAndOrientation(probe, centre.tolist(), [0, 0, 0, 1])
            points = client.getClosestPoints(probe, plate.bodies["plate"], 0.01)
            nearest = min(points, key=lambda pt: pt[8])
            assert nearest[8] == pytest.approx(PROBE_GAP_M - MARGIN_M, abs=2e-5), name
            # contactNormalOnB points from the plate (B) towards the probe (A).
            assert np.dot(nearest[7], normal) == pytest.approx(1.0, abs=1e-3), name
