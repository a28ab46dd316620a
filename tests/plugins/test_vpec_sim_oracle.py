"""The oracle estimator: ground truth warped into the frame, the same path as sensor labels."""

from __future__ import annotations

import pytest

from vpec_skills.errors import InvalidInputError
from vpec_skills.interfaces import PressureEstimator
from vpec_skills.registry import load_camera, load_driver, load_estimator


def test_oracle_force_matches_ground_truth() -> None:
    drv = load_driver("sim", scene="tendon_sensor", seed=0)
    with load_camera("sim", driver=drv, view=0, width=240, height=192) as cam:
        est = load_estimator("oracle", driver=drv, camera=cam)
        assert isinstance(est, PressureEstimator) and est.gripper == "tendon"
        drv.move_by("lift", -0.044)
        frames = [cam.read() for _ in range(45)]
    pimg = est.estimate(frames[-1])
    gt = drv.ground_truth()  # type: ignore[attr-defined]
    assert gt.force > 1.0
    assert pimg.pressure.shape == (192, 240)
    assert pimg.timestamp == frames[-1].timestamp
    assert pimg.force == pytest.approx(gt.force, rel=0.05)
    old = est.estimate(frames[-5])
    assert old.timestamp == frames[-5].timestamp
    with pytest.raises(InvalidInputError, match="no ground truth"):
        est.estimate(frames[0])


def test_oracle_checks_gripper() -> None:
    drv = load_driver("sim", scene="tendon_table")
    with pytest.raises(Exception, match="pneumatic"):
        load_estimator("oracle", driver=drv, gripper="pneumatic")


def test_oracle_sees_contacts_off_the_sensor_area() -> None:
    """On a plain table the oracle covers the table around the sensor, not only its 23 x 13 cm."""
    drv = load_driver(
        "sim", scene={"gripper": "tendon", "sensor": False, "robot": {"x": 0.12, "y": 0.2}}
    )
    with load_camera("sim", driver=drv, view=0, width=240, height=192) as cam:
        est = load_estimator("oracle", driver=drv, camera=cam)
        drv.press_until(3.0)  # type: ignore[attr-defined]
        gt = drv.ground_truth()  # type: ignore[attr-defined]
        assert gt.fingertips[:, 1].min() > 0.14  # off the sensor-sized grid
        assert gt.pressure.force < 0.5 * gt.force
        pimg = est.estimate(cam.read())
    assert pimg.force == pytest.approx(gt.force, rel=0.06)
