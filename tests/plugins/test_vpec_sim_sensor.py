"""The virtual Sensel Morph."""

from __future__ import annotations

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
