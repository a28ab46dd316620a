"""The world's actuators: Stretch-like joint limits, one motion profile per joint, the gripper.

:class:`Axis` is a joint's motor side (trapezoidal profile toward its goal, backlash between
motor and joint, the filtered effort its guarded contact watches); :func:`make_axes` builds the
five of a scene; :func:`tendon_theta` and :func:`pneu_pressure` turn a commanded aperture into
the tendon gripper's closing angle or the pneumatic one's pressure.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from vpec_sim.model import (
    ARM_MAX,
    LIFT_MAX,
    TENDON_MAX_TORQUE,
    pneumatic_aperture,
    tendon_aperture,
)
from vpec_sim.scene import Imperfections

EFFORT_TAU = 0.03
"""Time constant (s) of the Dynamixels' (wrist yaw, gripper) load filter; the steppers' effort
is filtered as their firmware does (:mod:`vpec_sim.proprioception`)."""


@dataclass
class JointSpec:
    """Limits of one commanded joint: position range, default and maximum speed, acceleration,
    maximum effort (N or N m), the effort fraction that trips a fault, and backlash."""

    lo: float
    hi: float
    speed: float
    max_speed: float
    accel: float
    max_effort: float
    effort_limit: float
    backlash: float = 0.0


JOINT_SPECS: dict[str, JointSpec] = {
    "lift": JointSpec(0.0, LIFT_MAX, 0.11, 0.15, 0.6, 45.0, 0.6, 0.0008),
    "arm": JointSpec(0.0, ARM_MAX, 0.15, 0.4, 0.6, 40.0, 0.6, 0.0012),
    "base": JointSpec(-5.0, 5.0, 0.05, 0.1, 0.3, 150.0, 0.6),
    "wrist_yaw": JointSpec(-1.75, 4.0, 1.0, 3.0, 4.0, 1.5, 0.8, 0.01),
    "gripper": JointSpec(-0.03, 0.1, 0.08, 0.2, 0.6, TENDON_MAX_TORQUE, 0.9),
}
"""Stretch-like defaults (m, m/s, rad, N; the gripper in metres of aperture)."""


@dataclass
class Axis:
    """Motion profile of one joint: motor position, velocity and goal, with backlash output."""

    spec: JointSpec
    motor: float
    goal: float
    vel: float = 0.0
    speed: float = 0.0
    out: float = 0.0
    effort: float = 0.0
    limit: float = 1.0
    backlash: float = 0.0
    faulted: bool = False

    def step(self, dt: float) -> None:
        """Advance the profile ``dt`` s toward the goal (acceleration- and speed-limited)."""
        dist = self.goal - self.motor
        vmax = min(self.speed, math.sqrt(2.0 * self.spec.accel * abs(dist)))
        want = math.copysign(vmax, dist)
        dv = self.spec.accel * dt
        self.vel += min(max(want - self.vel, -dv), dv)
        nxt = self.motor + self.vel * dt
        if (self.goal - nxt) * dist <= 0.0 and abs(self.vel) <= 2 * dv:
            nxt, self.vel = self.goal, 0.0
        self.motor = nxt
        half = self.backlash / 2.0
        if self.motor - self.out > half:
            self.out = self.motor - half
        elif self.out - self.motor > half:
            self.out = self.motor + half

    @property
    def moving(self) -> bool:
        """Whether the profile is still running."""
        return self.vel != 0.0 or self.motor != self.goal


def _table(fn: Callable[[float], float], lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    xs = np.linspace(lo, hi, 801)
    ys = np.array([fn(x) for x in xs])
    order = np.argsort(ys)
    return ys[order], xs[order]


_TENDON_AP, _TENDON_TH = _table(tendon_aperture, -0.6, 0.6)
_PNEU_AP, _PNEU_P = _table(pneumatic_aperture, -0.45, 1.0)


def tendon_theta(aperture: float) -> float:
    """The tendon gripper's closing angle (rad) that gives ``aperture`` (m)."""
    return float(np.interp(aperture, _TENDON_AP, _TENDON_TH))


def pneu_pressure(aperture: float) -> float:
    """The pneumatic gripper's pressure (fraction of full) that gives ``aperture`` (m)."""
    return float(np.interp(aperture, _PNEU_AP, _PNEU_P))


def make_axes(
    gripper: str, start: Mapping[str, float], aperture: float, imp: Imperfections
) -> dict[str, Axis]:
    """The five joints at rest at ``start`` (lift, arm, wrist yaw; base at 0) with the gripper
    at ``aperture`` (clipped to the gripper's range), backlash where ``imp`` turns it on."""
    axes: dict[str, Axis] = {}
    for name, spec in JOINT_SPECS.items():
        s = JointSpec(**spec.__dict__)
        if name == "gripper" and gripper == "pneumatic":
            s.max_effort = 1.0
            s.lo = pneumatic_aperture(1.0)
            s.hi = pneumatic_aperture(-0.45)
        elif name == "gripper":
            s.lo = max(-0.03, tendon_aperture(0.55))
            s.hi = min(0.12, tendon_aperture(-0.55))
        pos = {
            "lift": start["lift"],
            "arm": start["arm"],
            "wrist_yaw": start["wrist_yaw"],
            "base": 0.0,
            "gripper": float(np.clip(aperture, s.lo, s.hi)),
        }[name]
        bl = 0.0
        if imp.backlash:
            bl = {
                "lift": imp.backlash_lift,
                "arm": imp.backlash_arm,
                "wrist_yaw": imp.backlash_wrist_yaw,
            }.get(name, 0.0)
        axes[name] = Axis(s, pos, pos, speed=s.speed, out=pos, limit=s.effort_limit, backlash=bl)
    return axes
