"""The sim's proprioception is as honest as a Stretch's: effort is no force sensor."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

import itertools

from vpec_sim.driver import SimDriver
from vpec_sim.proprioception import (
    EFFORT_TICK,
    UNIT_SPREAD,
    StepperDraw,
    StepperEffort,
    unit_stiffness_scale,
)


def _press(seed: int, fmax: float = 6.0, unit: int = 0) -> np.ndarray:
    """Lower the tendon gripper on the table at 3 mm/s to ``fmax``, hold, lift back off:
    (time, lift, true force, lift effort in N) per tick."""
    drv = SimDriver(scene="tendon_table", seed=seed, latency=0, gripper_unit=unit)
    w = drv.world
    gap = float(w.tip_positions()[:, 2].min())
    drv.move_by("lift", -(gap - 0.004))
    drv.wait_until_idle(5.0)
    drv.set_speed("lift", 0.003)
    drv.move_by("lift", -0.02)
    rows, phase, t_hold = [], 0, 0.0
    full = drv.max_efforts()["lift"]
    while w.time < 40.0:
        drv.step()
        st = drv.state()
        f = w.ground_truth().force
        rows.append((w.time, st.positions["lift"], f, st.efforts["lift"] * full))
        if phase == 0 and f > fmax:
            drv.stop()
            phase, t_hold = 1, w.time
        elif phase == 1 and w.time > t_hold + 1.0:
            drv.move_by("lift", 0.004)
            phase = 2
        elif phase == 2 and f <= 0.0 and w.time > t_hold + 2.5:
            break
    return np.array(rows)


def test_the_lift_effort_alone_is_off_by_more_than_a_newton_in_a_press() -> None:
    """Even the best straight line from effort to force, fitted on the press itself, is off
    by more than 1 N somewhere: the friction the motor overcomes flips with the direction."""
    r = _press(seed=11)
    pressing = r[:, 2] > 0.3
    line = np.polyfit(r[pressing, 3], r[pressing, 2], 1)
    off = r[pressing, 2] - np.polyval(line, r[pressing, 3])
    assert np.max(np.abs(off)) > 1.0


def _stiffness(r: np.ndarray) -> tuple[float, float]:
    """The fitted stiffness (N/m) of a press on the way down, and its RMS residual (N)."""
    i_hold = int(np.argmax(r[:, 2]))
    down = (r[:, 2] > 0.3) & (np.arange(len(r)) <= i_hold)
    k, c = np.polyfit(r[down, 1], r[down, 2], 1)
    resid = r[down, 2] - (k * r[down, 1] + c)
    return -float(k), float(np.sqrt(np.mean(resid**2)))


def test_travel_times_a_fitted_stiffness_tracks_the_press_on_the_way_down() -> None:
    k, rms = _stiffness(_press(seed=11))
    assert k > 1000.0
    assert rms < 0.3


def test_a_calibration_holds_for_its_unit_only() -> None:
    k0, _ = _stiffness(_press(seed=11, unit=0))
    k3, _ = _stiffness(_press(seed=11, unit=3))
    # unit 3's spring is 11 % stiffer than the design's; on the table that shows as 8 %
    # (2,674 against 2,478 N/m, 2026-12-23), beyond the fit's 0.15 N noise
    assert abs(k3 / k0 - 1.0) > 0.05
    assert (k3 > k0) == (unit_stiffness_scale(3) > unit_stiffness_scale(0))


def test_friction_and_drift_differ_between_worlds() -> None:
    a, b = SimDriver(scene="tendon_table", seed=1), SimDriver(scene="tendon_table", seed=2)
    assert a.world.steppers["lift"].d != b.world.steppers["lift"].d
    assert SimDriver(scene="tendon_table", seed=1).world.steppers["lift"].d == \
        a.world.steppers["lift"].d


def test_units_of_one_design_differ_by_up_to_the_spread() -> None:
    scales = [unit_stiffness_scale(u) for u in range(40)]
    assert all(abs(s - 1.0) <= UNIT_SPREAD for s in scales)
    assert max(scales) - min(scales) > UNIT_SPREAD
    assert unit_stiffness_scale(3) == unit_stiffness_scale(3)
    a = SimDriver(scene="tendon_table", gripper_unit=0).world
    b = SimDriver(scene="tendon_table", gripper_unit=3).world
    assert a.stiffness_scale != b.stiffness_scale


def test_stepper_effort_is_reported_in_ticks_and_low_passed() -> None:
    st = StepperEffort(45.0, StepperDraw(0.0, 0.0, 0.0, 100.0, 0.0))
    st.step(0.002, 0.0, 45.0 * 0.5, 0.0)
    assert 0.0 < st.filtered < 0.05
    r = st.reading()
    assert abs(r / EFFORT_TICK - round(r / EFFORT_TICK)) < 1e-9
    for k in range(500):
        st.step(0.002, 0.002 * k, 45.0 * 0.5, 0.0)
    assert st.filtered == pytest.approx(0.5, abs=0.01)


def test_friction_holds_while_the_joint_stands() -> None:
    st = StepperEffort(45.0, StepperDraw(4.0, 0.0, 0.0, 100.0, 0.0))
    for _ in range(200):
        st.step(0.002, 0.0, 0.0, -0.005)
    assert st.friction == pytest.approx(-4.0, abs=0.05)
    for _ in range(200):
        st.step(0.002, 0.0, 0.0, 0.0)
    assert st.friction == pytest.approx(-4.0, abs=0.05)


def test_the_gripper_load_refreshes_on_every_third_poll() -> None:
    drv = SimDriver(scene="tendon_table", seed=0, latency=0)
    drv.state()
    drv.move_to("gripper", -0.02)
    seen = []
    for _ in range(9):
        drv.step()
        seen.append(drv.state().efforts["gripper"])
    changes = sum(1 for a, b in itertools.pairwise(seen) if a != b)
    assert 1 <= changes <= 3


def test_the_guarded_contact_needs_the_effort_past_its_limit_for_50_ms() -> None:
    drv = SimDriver(scene="tendon_table", seed=0, latency=0)
    w = drv.world
    drv.set_effort_limit("lift", 0.2)
    drv.set_speed("lift", 0.01)
    drv.move_by("lift", -0.06)
    over = None
    while w.time < 15.0 and not w.faults:
        drv.step()
        if over is None and abs(w.axes["lift"].effort) > 0.2:
            over = w.time
    assert "lift:effort_limit" in w.faults
    assert over is not None and w.time - over >= 0.05 - 1.0 / 30.0
