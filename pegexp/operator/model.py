"""The synthetic operator: a hand on the haptic handle, eyes on the wrist camera.

What it knows: the nominal scene and the machine's plan (the virtual view;
the plan is the same in every run, so a familiar user knows it), the force on
its hand (through the hand-device dynamics), and camera percepts
(:class:`pegexp.sim.camera.Percept`), each available only a visual delay
after the frame was taken. It never sees the true hole otherwise.

How it acts (the paper's Fig. 10 narrative):

* ``follow``: it moves with the familiar plan and lets the fixture lead;
* ``align``: once a percept shows the hole and the peg misaligned beyond its
  tolerance, it takes over with corrective submovements of its intended hand
  position: minimum-jerk, duration from Fitts' law, endpoint noise growing
  with the movement. Each aims the *seen* peg at a point above the *seen* hole,
  so it closes its loop on the camera image, not on its hand: while alpha is
  near 1/2 the peg moves only part of the way, and the next look corrects the
  rest;
* ``descend``: aligned, it lowers the peg at a comfortable speed and keeps
  pushing down once it sees it in the hole; if the peg stops on the plate
  beside the hole, it lifts, re-aligns and tries again.

The hand is an impedance (M, B, K) pulling the handle toward the intended
position, with a small physiological tremor on top.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from pegexp.control.trajectory import MachineTrajectory
from pegexp.operator.config import HandConfig, ProfileConfig
from pegexp.sim.camera import Percept

MM = 1e-3
BORE_CLEARANCE_MM = 1.0  # what a user learns about the hole: the peg fits with ~1 mm play
STUCK_GAP_MM = 1.0  # seen gap under which the peg is on the plate
TREMOR_TIME_CONSTANT_S = 0.02


class SyntheticOperator:
    def __init__(
        self,
        profile: ProfileConfig,
        hand: HandConfig,
        plan: MachineTrajectory,
        rng: np.random.Generator,
    ) -> None:
        self.p = profile
        self.hand = hand
        self.plan = plan
        self.rng = rng
        # This run's person: a delay and speeds drawn around the profile's.
        self.delay_s = max(0.05, rng.normal(profile.visual_delay_s, profile.visual_delay_sd_s))
        spread = max(0.0, profile.speed_sd_fraction)
        self.speed_m_per_s = (
            profile.descent_speed_mm_per_s * MM * max(0.3, 1.0 + spread * rng.standard_normal())
        )
        self.fitts_b = profile.fitts_b_s_per_bit * max(0.3, 1.0 + spread * rng.standard_normal())
        self.tolerance_m = profile.tolerance_mm * MM
        self.hover_m = profile.hover_gap_mm * MM
        self.caution_m = profile.caution_gap_mm * MM
        self.mode = "follow"
        self._inbox: deque[Percept] = deque()
        self._seen: Percept | None = None  # newest percept that has arrived
        self.intent = np.zeros(3)
        self.x = np.zeros(3)
        self.v = np.zeros(3)
        self.tremor = np.zeros(3)
        self._move: tuple[float, float, np.ndarray, np.ndarray] | None = None
        self._next_look_s = 0.0
        self.submovements = 0
        self.workspace_centre = plan.goal_m
        self.workspace_half = hand.workspace_mm * MM

    # -- the operator's senses ----------------------------------------------------------
    def perceive(self, percept: Percept) -> None:
        """A camera frame; it reaches the operator's awareness after the visual delay."""
        self._inbox.append(percept)

    def _update_seen(self, t_s: float) -> None:
        while self._inbox and self._inbox[0].t_s + self.delay_s <= t_s:
            self._seen = self._inbox.popleft()

    # -- moving -----------------------------------------------------------------------------
    def reset(self, q0: np.ndarray) -> np.ndarray:
        self.x = np.array(q0, dtype=float)
        self.intent = self.x.copy()
        self.v = np.zeros(3)
        return self.x.copy()

    def _start_move(self, t_s: float, displacement: np.ndarray, duration_s: float) -> None:
        noise = self.rng.normal(0.0, self.p.motor_noise_fraction, 3) * np.linalg.norm(displacement)
        target = self.intent + displacement + noise
        self._move = (t_s, max(duration_s, 0.05), self.intent.copy(), target)
        self.submovements += 1

    def _fitts_s(self, distance_m: float) -> float:
        width = 2 * max(self.tolerance_m, 1e-4)
        return self.p.fitts_a_s + self.fitts_b * math.log2(distance_m / width + 1.0)

    def _intent_at(self, t_s: float) -> None:
        if self._move is None:
            return
        t0, duration, start, target = self._move
        s = min(1.0, (t_s - t0) / duration)
        shape = s**3 * (10 - 15 * s + 6 * s * s)  # minimum jerk (Flash & Hogan 1985)
        self.intent = start + (target - start) * shape
        if s >= 1.0:
            self._move = None
            # Re-look: judge the result on a frame taken after the movement ended.
            self._next_look_s = t_s + self.delay_s

    def _decide(self, t_s: float) -> None:
        seen = self._seen
        if seen is None or seen.gap_m is None:
            return
        if self._move is not None or t_s < self._next_look_s:
            return
        gap = seen.gap_m  # tip height above the plate, as seen
        hole = seen.hole_from_tip_m  # hole minus tip, as seen; None out of view
        lateral = np.zeros(2) if hole is None else hole[:2]
        misalignment = math.inf if hole is None else float(np.hypot(*lateral))
        if self.mode == "follow":
            if misalignment <= self.tolerance_m or gap > self.caution_m:
                return  # on target, or the plate still far: let the machine lead
            # The hole is off, or the plate is near and the hole not yet seen: take over.
            self.mode = "align"
        stuck = misalignment > BORE_CLEARANCE_MM * MM and gap < STUCK_GAP_MM * MM
        if self.mode == "descend" and stuck:
            # Stopped on the plate beside the hole: lift, then align again.
            self.mode = "align"
            up = np.array([0.0, 0.0, self.hover_m])
            self._start_move(t_s, up, self._fitts_s(self.hover_m))
            return
        if self.mode == "align":
            if misalignment <= self.tolerance_m and gap <= self.hover_m + 5 * MM:
                self.mode = "descend"
            else:
                # While aligning it never lowers the hand: only lifts to keep the hover gap.
                correction = np.array([lateral[0], lateral[1], max(0.0, self.hover_m - gap)])
                distance = float(np.linalg.norm(correction))
                if distance > 0.5 * self.tolerance_m:
                    self._start_move(t_s, correction, self._fitts_s(distance))
                return
        if self.mode == "descend":
            if misalignment > self.tolerance_m and gap > STUCK_GAP_MM * MM:
                self.mode = "align"
                return
            # Lower the peg into the hole and on through it, at a comfortable speed.
            push = max(gap, 0.0) + 15 * MM
            down = np.array([lateral[0], lateral[1], -push])
            self._start_move(t_s, down, push / self.speed_m_per_s)

    def step(
        self, dt_s: float, t_s: float, f_haptic_n: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """One haptic-rate step: hand-device dynamics under the haptic force. Returns (q_h, q̇_h)."""
        self._update_seen(t_s)
        if self.mode == "follow":
            self.intent = self.plan.position(t_s - self.p.plan_lag_s)
        self._decide(t_s)
        self._intent_at(t_s)
        # Tremor: low-passed Gaussian noise, std tremor_mm.
        keep = math.exp(-dt_s / TREMOR_TIME_CONSTANT_S)
        kick = self.p.tremor_mm * MM * math.sqrt(1 - keep * keep)
        self.tremor = keep * self.tremor + kick * self.rng.standard_normal(3)
        h = self.hand
        force = (
            f_haptic_n
            + h.stiffness_n_per_m * (self.intent + self.tremor - self.x)
            - h.damping_n_s_per_m * self.v
        )
        self.v = self.v + dt_s * force / h.mass_kg
        self.x = self.x + dt_s * self.v
        outside = np.abs(self.x - self.workspace_centre) > self.workspace_half
        if outside.any():  # the device's mechanical stops
            self.x = np.clip(
                self.x,
                self.workspace_centre - self.workspace_half,
                self.workspace_centre + self.workspace_half,
            )
            self.v[outside] = 0.0
        return self.x, self.v
