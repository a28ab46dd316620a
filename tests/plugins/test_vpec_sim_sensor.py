"""The virtual Sensel Morph."""

from __future__ import annotations

import itertools

import pytest

from vpec_skills.interfaces import PressureSensor
from vpec_skills.registry import load_driver, load_sensor


def test_sensor_frame_shape_units_and_force() -> None:
    drv = load_driver("sim", scene="tendon_sensor", seed=0)
    sen = load_sensor("sim", driver=drv)
    assert isinstance(sen, PressureSensor)
    drv.press_until(3.0)  # type: ignore[attr-defined]
    f = sen.read()
    assert f.pressure.shape == (105, 185) and f.pitch == 0.00125
    assert f.size_m == pytest.approx((0.23125, 0.13125))
    assert f.force == pytest.approx(drv.ground_truth().force, rel=0.02)  # type: ignore[attr-defined]
    assert f.timestamp == drv.sim_time  # type: ignore[attr-defined]


def test_no_sensor_in_scene() -> None:
    drv = load_driver("sim", scene="tendon_table")
    with pytest.raises(Exception, match="no sensor"):
        load_sensor("sim", driver=drv)


def test_sensor_on_its_own_100_hz_clock() -> None:
    from vpec_sim.driver import SimDriver
    from vpec_sim.sensor import SimSensor

    drv = SimDriver("tendon_sensor", seed=0)
    sen = SimSensor(drv, rate=100.0)
    stamps = []
    for _ in range(6):
        drv.step(1)
        stamps.append(sen.read().timestamp)
    assert all(b > a for a, b in itertools.pairwise(stamps))
    assert 0 <= drv.sim_time - stamps[-1] < 0.0105
    gaps = [b - a for a, b in itertools.pairwise(stamps)]
    assert all(0.02 < g < 0.045 for g in gaps)
    sen.close()
    assert sen._sample not in drv.world.substep_hooks
