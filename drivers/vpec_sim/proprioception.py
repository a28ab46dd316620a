"""What the simulated robot feels about itself, as a Stretch reports it.

A Stretch's stepper joints (lift, arm, base) report the motor controller's *commanded* current,
low-passed at about 2 Hz in the firmware and quantised to its tick, not a measured force. That
current carries what the motor overcomes besides the load: the gravity feed-forward, the
carriage's Coulomb and viscous friction, and it drifts with battery voltage
(docs/simulation.md, *Proprioception*, names the sources). :class:`StepperEffort` models that for
one joint, with its friction and drift drawn per world.

The fingertips' spring differs from one gripper of a design to the next (material, wear):
:func:`unit_stiffness_scale` draws a unit's scale from a seed of its own, so a compliance
calibration holds for the unit it was fitted on and a design constant is never exact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

EFFORT_CUTOFF_HZ = 2.0
"""Cut-off of the firmware's low-pass on the commanded current (hello_stepper)."""
EFFORT_TICK = 0.0039
"""One controller tick as a fraction of full effort: 17.25 mA of the lift's 4.4 A."""
GUARD_HOLD_S = 0.05
"""The filtered effort must stay past a guarded-contact threshold this long to trip."""
DYNAMIXEL_LOAD_STEP = 0.001
"""A Dynamixel's present load comes in 0.1 % steps."""
DYNAMIXEL_REFRESH = 3
"""A Dynamixel's load is read on every third status poll only."""
UNIT_SPREAD = 0.15
"""Half-width of the fingertip stiffness spread between units of one design (fraction)."""

FRICTION_RANGES: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {
    "lift": ((2.0, 5.0), (10.0, 40.0)),
    "arm": ((1.5, 4.0), (10.0, 30.0)),
    "base": ((3.0, 8.0), (20.0, 60.0)),
}
"""Per joint: Coulomb friction (N) and viscous friction (N s/m) ranges a world draws from."""
GRAVITY_FEED_FORWARD = {"lift": 0.27}
"""The lift's gravity feed-forward as a fraction of full effort (1.2 A of 4.4 A)."""


@dataclass(frozen=True)
class StepperDraw:
    """One world's draw of a stepper joint's effort imperfections.

    Attributes:
        coulomb: Coulomb friction the motor overcomes (N).
        viscous: viscous friction (N s/m).
        drift_amplitude: relative amplitude of the battery-voltage drift of the reading.
        drift_period: period of that drift (s).
        drift_phase: its phase (rad).
    """

    coulomb: float
    viscous: float
    drift_amplitude: float
    drift_period: float
    drift_phase: float

    @staticmethod
    def draw(joint: str, rng: np.random.Generator) -> StepperDraw:
        """A seeded draw for ``joint`` (one of :data:`FRICTION_RANGES`)."""
        (c0, c1), (v0, v1) = FRICTION_RANGES[joint]
        return StepperDraw(
            coulomb=float(rng.uniform(c0, c1)),
            viscous=float(rng.uniform(v0, v1)),
            drift_amplitude=float(rng.uniform(0.01, 0.04)),
            drift_period=float(rng.uniform(60.0, 240.0)),
            drift_phase=float(rng.uniform(0.0, 2 * math.pi)),
        )


class StepperEffort:
    """The effort a Stretch stepper reports, from the force its actuator applies.

    Each physics step takes the actuator's force and the joint's velocity, adds the friction
    the motor overcomes (a Dahl model: Coulomb once the joint has moved about 0.2 mm one way,
    holding its last value while the joint stands, so a press read at rest depends on how the
    joint got there) and the gravity feed-forward, scales the sum by the battery's drift,
    low-passes it at :data:`EFFORT_CUTOFF_HZ` and reports it, less the nominal feed-forward the
    driver folds out (as stretch_body's ``pseudo_N_to_effort_pct`` does), in ticks.

    Args:
        full_scale: the joint's full effort (N).
        draw: this world's friction and drift.
        gravity: the gravity feed-forward (fraction of full effort).
    """

    def __init__(self, full_scale: float, draw: StepperDraw, gravity: float = 0.0) -> None:
        self.full = float(full_scale)
        self.d = draw
        self.gravity = float(gravity)
        self._sigma = draw.coulomb / 2e-4
        self.reset()

    def reset(self) -> None:
        """At rest, unloaded, friction relaxed."""
        self.friction = 0.0
        self.filtered = 0.0

    def drift(self, t: float) -> float:
        """The battery's relative scale on the reading at time ``t`` (s)."""
        d = self.d
        return 1.0 + d.drift_amplitude * math.sin(2 * math.pi * t / d.drift_period + d.drift_phase)

    def step(self, dt: float, t: float, force: float, velocity: float) -> float:
        """Advance ``dt`` s with the actuator's ``force`` (N) and joint ``velocity`` (m/s);
        returns the filtered reading (fraction of full effort, nominal feed-forward removed)."""
        dx = velocity * dt
        if dx != 0.0:
            c = self.d.coulomb
            self.friction += self._sigma * dx * (1.0 - math.copysign(1.0, dx) * self.friction / c)
            self.friction = min(max(self.friction, -c), c)
        commanded = force + self.friction + self.d.viscous * velocity
        current = self.drift(t) * (commanded / self.full + self.gravity) - self.gravity
        alpha = dt / (dt + 1.0 / (2 * math.pi * EFFORT_CUTOFF_HZ))
        self.filtered += (current - self.filtered) * alpha
        return self.filtered

    def reading(self) -> float:
        """The reported effort: the filtered value in whole ticks."""
        return round(self.filtered / EFFORT_TICK) * EFFORT_TICK


def dynamixel_load(value: float) -> float:
    """A Dynamixel's present load (fraction of full) in its 0.1 % steps."""
    return round(value / DYNAMIXEL_LOAD_STEP) * DYNAMIXEL_LOAD_STEP


def unit_stiffness_scale(unit: int) -> float:
    """The fingertip stiffness of gripper unit ``unit`` relative to its design: unit 0 is the
    reference unit the design was measured on (exactly 1); every other is drawn uniformly within
    ±:data:`UNIT_SPREAD` from a seed of the unit's own."""
    if unit == 0:
        return 1.0
    rng = np.random.default_rng([0x5E7, int(unit)])
    return float(1.0 + rng.uniform(-UNIT_SPREAD, UNIT_SPREAD))
