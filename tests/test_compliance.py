"""The compliance calibration: fitting a unit's spring, its file, and recording presses."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vpec_skills.compliance import Compliance, fit_compliance, record_presses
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
