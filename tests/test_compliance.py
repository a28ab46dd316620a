"""The compliance calibration: fitting a unit's spring and grip coupling, its file, and
recording presses and closes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vpec_skills.compliance import (
    CloseRecord,
    Compliance,
    fit_compliance,
    fit_grip_coupling,
    record_closes,
    record_presses,
)
from vpec_skills.errors import InvalidInputError


def _press(k: float, contact: float, n: int = 30, noise: float = 0.0,
           seed: int = 0) -> tuple[list[float], list[float]]:
    rng = np.random.default_rng(seed)
    lifts = contact - np.linspace(0.0, 0.003, n)
    forces = k * (contact - lifts) + rng.normal(0.0, noise, n)
    return list(lifts), list(forces)


def test_fit_recovers_one_stiffness_across_presses_at_different_heights() -> None:
    presses = [_press(2000.0, 0.94, noise=0.05, seed=1), _press(2000.0, 0.95, noise=0.05, seed=2)]
    comp = fit_compliance(presses, gripper="tendon", unit="7", source="synthetic")
    assert comp.stiffness == pytest.approx(2000.0, rel=0.01)
    assert comp.residual_std < 0.1
    assert comp.unit == "7" and comp.samples > 40


def test_spread_covers_the_presses_own_slopes() -> None:
    comp = fit_compliance([_press(1800.0, 0.94), _press(2200.0, 0.95)])
    assert comp.spread == pytest.approx(0.1, abs=0.02)
    assert comp.softest < 1800.0 * 1.01


def test_too_few_pressing_samples_is_a_clear_error() -> None:
    with pytest.raises(InvalidInputError, match="pressing samples"):
        fit_compliance([_press(2000.0, 0.94, n=5)])


def test_a_force_that_falls_as_the_lift_comes_down_is_refused() -> None:
    lifts, forces = _press(2000.0, 0.94)
    with pytest.raises(InvalidInputError, match="does not grow"):
        fit_compliance([(lifts, forces[::-1])])


def test_travel_bound_is_max_force_on_the_softest_spring() -> None:
    comp = Compliance(stiffness=2000.0, spread=0.2)
    assert comp.travel_bound(8.0) == pytest.approx(8.0 / 1600.0)


def test_file_round_trip_and_bad_files(tmp_path: Path) -> None:
    comp = Compliance(stiffness=2151.0, spread=0.12, unit="0", source="sim sensor")
    path = comp.save(tmp_path / "unit.json")
    assert Compliance.load(path) == comp
    with pytest.raises(InvalidInputError, match="does not exist"):
        Compliance.load(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text('{"format": "something-else"}')
    with pytest.raises(InvalidInputError, match="not a vpec-compliance"):
        Compliance.load(tmp_path / "bad.json")
    with pytest.raises(InvalidInputError, match="stiffness must be positive"):
        Compliance(stiffness=-1.0)


def test_presses_on_the_sim_sensor_refit_the_bundled_calibration() -> None:
    pytest.importorskip("mujoco")
    from vpec_sim.driver import SimDriver, bundled_compliance
    from vpec_sim.sensor import SimSensor

    with SimDriver(scene="tendon_sensor", seed=1, gripper_unit=0, latency=0) as drv:
        presses = record_presses(drv, SimSensor(drv), presses=3)
    fit = fit_compliance(presses)
    assert fit.stiffness == pytest.approx(
        Compliance.load(bundled_compliance("tendon")).stiffness, rel=0.05)


def _close(k: float, coupling: float, splay: float, sag: float = 5e-5) -> CloseRecord:
    """A press to 3 N, then a close at a standing lift that sags ``sag`` m per newton."""
    lift, force, effort, closing = [], [], [], []
    for f in np.linspace(0.5, 3.0, 10):
        lift.append(0.9 - f / k)
        force.append(float(f))
        effort.append(-splay * float(f))
        closing.append(False)
    z0, e0 = lift[-1], effort[-1]
    for g in np.linspace(0.02, 0.4, 15):
        bend = coupling * float(g)
        z = z0 + sag * bend
        spring = k * (z0 - z)
        lift.append(z)
        force.append(3.0 + spring + bend)
        effort.append(e0 - float(g) - splay * spring)
        closing.append(True)
    return CloseRecord(tuple(lift), tuple(force), tuple(effort), tuple(closing))


def test_closes_at_a_standing_lift_fit_the_grip_coupling_and_the_press_effort() -> None:
    c, a = fit_grip_coupling([_close(2000.0, 27.0, 0.01), _close(2000.0, 27.0, 0.01, 1e-4)],
                             2000.0)
    assert c == pytest.approx(27.0, rel=0.02)
    assert a == pytest.approx(0.01, rel=0.02)


def test_a_close_without_effort_or_press_is_a_clear_error() -> None:
    rec = _close(2000.0, 27.0, 0.01)
    flat = CloseRecord(rec.lift, rec.force, (0.0,) * len(rec.effort), rec.closing)
    with pytest.raises(InvalidInputError, match="effort did not change"):
        fit_grip_coupling([flat], 2000.0)
    unpressed = CloseRecord(rec.lift, rec.force, rec.effort, (True,) * len(rec.closing))
    with pytest.raises(InvalidInputError, match="pressing samples before the close"):
        fit_grip_coupling([unpressed], 2000.0)
    with pytest.raises(InvalidInputError, match="grip_coupling must be finite"):
        Compliance(stiffness=2000.0, grip_coupling=float("nan"))


def test_closes_on_the_sim_sensor_refit_the_bundled_grip_coupling(tmp_path: Path) -> None:
    pytest.importorskip("mujoco")
    from vpec_sim.driver import SimDriver, bundled_compliance
    from vpec_sim.sensor import SimSensor

    bundled = Compliance.load(bundled_compliance("tendon"))
    with SimDriver(scene="tendon_sensor", seed=2, gripper_unit=0, latency=0) as drv:
        closes = record_closes(drv, SimSensor(drv), closes=1)
        assert drv.state().positions["gripper"] > 0.04
    c, a = fit_grip_coupling(closes, bundled.stiffness)
    assert c == pytest.approx(bundled.grip_coupling, rel=0.1)
    assert a == pytest.approx(bundled.grip_press_effort, rel=0.25)
    path = Compliance(stiffness=bundled.stiffness, grip_coupling=c, grip_press_effort=a).save(
        tmp_path / "unit.json")
    assert Compliance.load(path).grip_coupling == c
