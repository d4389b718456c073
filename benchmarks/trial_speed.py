"""Speed of one autonomous trial (a benchmark, not a test; issue 3's targets).

Prints
* the real-time factor: simulated seconds / wall seconds of one trial;
* the overhead ratio: the trial's wall time over the wall time of stepping a
  ``PhysicalWorld`` built the same way (same geometry, hole, time step, start
  pose) for the same number of physics steps with no Python control in the
  loop, just ``client.stepSimulation()``.

The bare world replays where the trial's peg was, because that sets the
physics cost: stepping with the peg above the plate costs ~5 us, with the peg
inside the hole (its box overlapping the plate's sectors) ~30 us. The bare run
steps, with no torques, first with the arm at the trial's start pose (peg far
above the plate) for as many steps as the trial's tip was more than the contact
breaking threshold above the true surface, then with the arm at the trial's
final tip position (IK) for the rest. For the default trial (aligned) the peg
never touches the plate (peak force 0; the script says so when it does, and then
the bare run lacks contact and the ratio is overstated). Medians of repeats.

    taskset -c 0 python benchmarks/trial_speed.py            # one core
    python benchmarks/trial_speed.py --profile               # cProfile by tottime
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import time

import numpy as np

from pegexp.experiment.protocol import Protocol
from pegexp.experiment.trial import run_trial
from pegexp.sim.world import HOME_RAD, PhysicalWorld, VirtualWorld

MM = 1e-3
TARGET_RTF = 15.0
TARGET_RATIO = 2.0
CONTACT_BREAKING_M = 0.002  # PhysicalWorld sets it


def timed_trial(protocol: Protocol, offset_x_m: float, offset_z_m: float):
    start = time.perf_counter()
    result, trace = run_trial(protocol, "autonomous", offset_x_m, offset_z_m, seed=0)
    return time.perf_counter() - start, result, trace


def bare_phases(protocol: Protocol, trace, hole_top_z_m: float) -> list[tuple[np.ndarray, int]]:
    """(joint angles, steps): start pose while the trial's tip was well above the plate, then
    the final pose; the joint angles are IK solutions of the trace's first and last tip."""
    substeps = round(protocol.rates.physics_hz / protocol.rates.high_level_hz)
    tick_s = 1.0 / protocol.rates.high_level_hz
    steps = round(float(trace["t_s"][-1]) * protocol.rates.physics_hz)
    near = trace["tip_m"][:, 2] < hole_top_z_m + CONTACT_BREAKING_M + 1e-3
    near_steps = min(steps, int(near.sum()) * substeps)
    hole = np.array(protocol.scene.hole_position_mm) * MM
    with VirtualWorld(protocol.geometry, protocol.robot, hole, tick_s, substeps) as virtual:
        first, _ = virtual.solve_ik(trace["tip_m"][0], HOME_RAD, iterations=200)
        last, _ = virtual.solve_ik(trace["tip_m"][-1], HOME_RAD, iterations=200)
    return [(first, steps - near_steps), (last, near_steps)]


def timed_bare_steps(
    protocol: Protocol, offset_x_m: float, offset_z_m: float, phases: list[tuple[np.ndarray, int]]
) -> float:
    """Wall seconds of bare stepSimulation calls: (joint angles, steps) per phase.

    World construction and the reset between phases are not counted.
    """
    hole = np.array(protocol.scene.hole_position_mm) * MM + [offset_x_m, 0.0, offset_z_m]
    step_s = 1.0 / protocol.rates.physics_hz
    total = 0.0
    with PhysicalWorld(protocol.geometry, protocol.robot, hole, step_s, phases[0][0]) as world:
        step = world.client.stepSimulation
        for theta, steps in phases:
            for i, angle in enumerate(theta):
                world.client.resetJointState(world.arm, i, float(angle))
            start = time.perf_counter()
            for _ in range(steps):
                step()
            total += time.perf_counter() - start
    return total


def profile_trial(protocol: Protocol, offset_x_m: float, offset_z_m: float, top: int) -> str:
    profiler = cProfile.Profile()
    profiler.enable()
    run_trial(protocol, "autonomous", offset_x_m, offset_z_m, seed=0)
    profiler.disable()
    out = io.StringIO()
    pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(top)
    return out.getvalue()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--offset-x-mm", type=float, default=0.0)
    parser.add_argument("--offset-z-mm", type=float, default=0.0)
    parser.add_argument("--profile", action="store_true", help="also cProfile one trial")
    parser.add_argument("--top", type=int, default=15, help="functions shown by --profile")
    args = parser.parse_args()
    protocol = Protocol()
    dx, dz = args.offset_x_mm * MM, args.offset_z_mm * MM

    # Warm-up. The first trial of a process also builds what later trials of the same
    # set-up reuse (PyBullet clients, machine trajectory, start pose, the virtual world's
    # remembered steps); its time is printed too.
    cold_s, _, _ = timed_trial(protocol, dx, dz)
    trial_s, sim_s, steps = [], None, None
    for _ in range(args.repeats):
        wall, result, trace = timed_trial(protocol, dx, dz)
        trial_s.append(wall)
        sim_s = float(trace["t_s"][-1])  # the instant the outcome was decided
        steps = round(sim_s * protocol.rates.physics_hz)
    hole_top_z = protocol.scene.hole_position_mm[2] * MM + dz
    phases = bare_phases(protocol, trace, hole_top_z)
    bare_s = [timed_bare_steps(protocol, dx, dz, phases) for _ in range(args.repeats)]

    trial_med, bare_med = statistics.median(trial_s), statistics.median(bare_s)
    rtf = sim_s / trial_med
    ratio = trial_med / bare_med
    print(
        f"trial: Δ_ex = {args.offset_x_mm:g} mm, Δ_ez = {args.offset_z_mm:g} mm, {result.outcome}"
    )
    print(
        f"  simulated {sim_s:.3f} s = {steps} physics steps, peak force {result.peak_force_n:.2f} N"
    )
    if result.peak_force_n > 0:
        print("  note: the trial touched the plate; the bare run does not (ratio overstated)")
    print(f"  bare run: {phases[0][1]} steps peg far above, {phases[1][1]} at the final pose")
    print(f"  trial wall time   median {trial_med * 1e3:7.1f} ms of {args.repeats}")
    print(f"  bare steps        median {bare_med * 1e3:7.1f} ms of {args.repeats}")
    print(f"  first trial of the process  {cold_s * 1e3:7.1f} ms (not in the medians)")
    print(f"real-time factor  {rtf:6.1f}   (target >= {TARGET_RTF:g})")
    print(f"trial / bare      {ratio:6.2f}   (target <= {TARGET_RATIO:g})")
    if args.profile:
        print(profile_trial(protocol, dx, dz, args.top))


if __name__ == "__main__":
    main()
