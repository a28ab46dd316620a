"""Ground-truth pressure: sums to MuJoCo's contact force, patch shapes, plain table, objects."""

from __future__ import annotations

import numpy as np
import pytest
from vpec_sim.driver import SimDriver
from vpec_sim.groundtruth import sensor_pressure
from vpec_sim.scene import SENSOR_COLS, SENSOR_PITCH, SENSOR_ROWS


@pytest.fixture(scope="module")
def pressed() -> SimDriver:
    drv = SimDriver("tendon_sensor", seed=0)
    drv.press_until(0.3)
    return drv


def _mujoco_normal_force(drv: SimDriver) -> float:
    import mujoco

    w = drv.world
    m, d = w.model, w.data
    grip = {m.geom(g).id for g in w.info.contact_geoms}
    surf = {m.geom(g).id for g in w.info.surface_geoms}
    f6 = np.zeros(6)
    total = 0.0
    for i in range(d.ncon):
        c = d.contact[i]
        if (c.geom1 in grip and c.geom2 in surf) or (c.geom2 in grip and c.geom1 in surf):
            mujoco.mj_contactForce(m, d, i, f6)
            total += f6[0]
    return total


def test_pressure_sums_to_contact_force(pressed: SimDriver) -> None:
    for target in (0.5, 3.0, 8.0):
        pressed.press_until(target)
        gt = pressed.ground_truth()
        f = _mujoco_normal_force(pressed)
        assert f >= target * 0.9
        assert gt.force == pytest.approx(f, rel=1e-9)
        assert gt.pressure is not None
        assert gt.pressure.pressure.shape == (SENSOR_ROWS, SENSOR_COLS)
        assert gt.pressure.pitch == SENSOR_PITCH
        assert gt.pressure.force == pytest.approx(f, rel=0.02)
        assert len(gt.fingertips) == 2
        assert gt.cop is not None


def test_patches_are_two_cup_shaped_ellipses(pressed: SimDriver) -> None:
    gt = pressed.ground_truth()
    assert gt.pressure is not None
    p = gt.pressure.pressure
    assert (p >= 0).all()
    import cv2

    n, _, stats, cents = cv2.connectedComponentsWithStats((p > 200).astype(np.uint8))
    assert n - 1 == 2
    for k in (1, 2):
        w, h = stats[k, 2], stats[k, 3]
        assert 8 <= w <= 22 and 8 <= h <= 22
    xy = (cents[1:] + 0.5) * SENSOR_PITCH
    tips = np.sort(gt.fingertips[:, 0])
    assert np.allclose(np.sort(xy[:, 0]), tips, atol=0.002)


def test_light_touch_is_a_ring() -> None:
    drv = SimDriver("tendon_sensor", seed=0)
    drv.press_until(0.4, step=0.0003)
    gt = drv.ground_truth()
    assert gt.pressure is not None
    p = gt.pressure.pressure
    x, y = gt.fingertips[0]
    c, r = int(x / SENSOR_PITCH), int(y / SENSOR_PITCH)
    centre = p[r - 1 : r + 2, c - 1 : c + 2].mean()
    assert centre < 0.5 * p[r - 9 : r + 10, c - 9 : c + 10].max()


def test_ground_truth_on_plain_table_and_objects_on_sensor() -> None:
    drv = SimDriver("tendon_table", seed=0)
    drv.press_until(2.0)
    gt = drv.ground_truth()
    assert gt.pressure is not None and gt.pressure.force == pytest.approx(gt.force, rel=0.02)
    obj = SimDriver(
        {"gripper": "tendon", "objects": [{"kind": "aa_battery", "x": 0.05, "y": 0.05}]}
    )
    obj.advance(0.3)
    assert obj.ground_truth().force == 0.0
    weight = sensor_pressure(obj.world).sum() * SENSOR_PITCH**2
    assert weight == pytest.approx(0.023 * 9.81, rel=0.05)


def test_patches_move_as_the_tips_slide() -> None:
    drv = SimDriver("tendon_sensor", seed=0, imperfections=False)
    drv.press_until(2.0)
    before = drv.ground_truth()
    assert before.cop is not None
    drv.set_speed("base", 0.02)
    drv.move_by("base", 0.03)
    drv.wait_until_idle(5.0)
    drv.advance(0.5)
    after = drv.ground_truth()
    assert after.force > 0.5 and len(after.fingertips) == 2
    dx = after.fingertips[:, 0].mean() - before.fingertips[:, 0].mean()
    assert 0.015 < dx < 0.032  # the tips follow the base, lagging by the flexures' bend
    assert abs(after.fingertips[:, 1].mean() - before.fingertips[:, 1].mean()) < 0.005
    # The patches moved with the tips: pressure sits under the new tip positions.
    assert after.pressure is not None
    p = after.pressure.pressure
    for x, y in after.fingertips:
        r, c = int(y / SENSOR_PITCH), int(x / SENSOR_PITCH)
        assert p[r - 8 : r + 9, c - 8 : c + 9].sum() > 0.04 * p.sum()
