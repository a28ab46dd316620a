"""The sim's actuators: a joint's motion profile, backlash, the gripper's aperture map."""

from __future__ import annotations

import dataclasses
import itertools

import pytest
from vpec_sim.actuators import JOINT_SPECS, Axis, make_axes, pneu_pressure, tendon_theta
from vpec_sim.model import pneumatic_aperture, tendon_aperture
from vpec_sim.scene import Imperfections


def test_a_profile_reaches_its_goal_within_its_speed() -> None:
    ax = Axis(JOINT_SPECS["lift"], 0.5, 0.6, speed=0.11, out=0.5)
    seen = []
    for _ in range(2000):
        ax.step(0.002)
        seen.append(ax.motor)
        if not ax.moving:
            break
    assert not ax.moving and ax.motor == 0.6
    assert max(seen) < 0.6 + 2e-4
    steps = [b - a for a, b in itertools.pairwise(seen)]
    assert max(steps) <= 0.11 * 0.002 + 1e-12


def test_backlash_keeps_the_joint_within_half_the_band_of_the_motor() -> None:
    ax = Axis(JOINT_SPECS["arm"], 0.1, 0.11, speed=0.15, out=0.1, backlash=0.002)
    while ax.moving:
        ax.step(0.002)
        assert abs(ax.motor - ax.out) <= 0.001 + 1e-12
    assert 0.109 - 2e-4 < ax.out < ax.motor
    ax.goal = 0.1
    while ax.moving:
        ax.step(0.002)
        assert abs(ax.motor - ax.out) <= 0.001 + 1e-12
    assert ax.motor < ax.out < 0.101 + 2e-4


def test_the_aperture_maps_invert_the_grippers() -> None:
    for th in (-0.3, 0.0, 0.4):
        assert tendon_theta(tendon_aperture(th)) == pytest.approx(th, abs=2e-3)
    for p in (0.0, 0.5, 0.9):
        assert pneu_pressure(pneumatic_aperture(p)) == pytest.approx(p, abs=3e-3)


def test_make_axes_clips_the_gripper_and_sets_backlash_only_when_on() -> None:
    start = {"lift": 0.4, "arm": 0.1, "wrist_yaw": 0.0}
    on = make_axes("tendon", start, 1.0, Imperfections())
    off = make_axes("tendon", start, 1.0, Imperfections.off())
    assert set(on) == set(JOINT_SPECS)
    g = on["gripper"]
    assert g.motor == g.goal == g.spec.hi < 1.0
    assert on["lift"].backlash == Imperfections().backlash_lift and off["lift"].backlash == 0.0
    assert on["base"].motor == 0.0 and on["lift"].motor == 0.4
    pneu = make_axes("pneumatic", start, 0.0, Imperfections.off())["gripper"]
    assert pneu.spec.max_effort == 1.0
    assert dataclasses.asdict(JOINT_SPECS["gripper"])["max_effort"] != 1.0
