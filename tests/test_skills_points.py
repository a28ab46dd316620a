"""Tests of vpec_skills.skills.points: the servoed image point and the path geometry."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from vpec_fake import HOMOGRAPHY, PX_PER_M

from vpec_skills.skills.points import (
    kinematic_jacobian,
    point_along,
    polyline_distance,
    px_per_metre,
    servo_point,
)
from vpec_skills.types import PressureState, Track


def _state(**kw: Any) -> PressureState:
    return PressureState(timestamp=0.0, force=1.0, force_rate=0.0, raw_force=1.0, contact=True,
                         **kw)


def test_servo_point_picks_the_requested_point() -> None:
    left = Track(position=(10.0, 20.0), velocity=(0.0, 0.0))
    right = Track(position=(30.0, 24.0), velocity=(0.0, 0.0))
    s = _state(left=left, right=right, peak_max=(29.0, 21.0), cop=(18.0, 20.0))
    assert servo_point(s, "peak") == (30.0, 24.0)
    assert servo_point(s, "fingertips") == (20.0, 22.0)
    assert servo_point(s, "cop") == (18.0, 20.0)
    lost = Track(position=(30.0, 24.0), velocity=(0.0, 0.0), missed=2)
    assert servo_point(_state(left=lost, peak_max=(5.0, 6.0)), "peak") == (5.0, 6.0)
    assert servo_point(_state(), "peak") is None


def test_the_image_scale_and_kinematic_jacobian_of_the_fake_camera() -> None:
    assert px_per_metre(HOMOGRAPHY, (50.0, 40.0)) == pytest.approx(PX_PER_M)
    J = kinematic_jacobian(HOMOGRAPHY, (0.04, 0.03))
    assert np.allclose(J, [[PX_PER_M, 0.0], [0.0, PX_PER_M]], atol=1e-6)
    J_arm_x = kinematic_jacobian(HOMOGRAPHY, (0.04, 0.03), axes=((0.0, 1.0), (1.0, 0.0)))
    assert np.allclose(J_arm_x, [[0.0, PX_PER_M], [PX_PER_M, 0.0]], atol=1e-6)


def test_path_walks_and_distances() -> None:
    path = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    assert np.allclose(point_along(path, -1.0), [0.0, 0.0])
    assert np.allclose(point_along(path, 12.0), [10.0, 2.0])
    assert np.allclose(polyline_distance([[5.0, 3.0], [13.0, 5.0]], path), [3.0, 3.0])
    assert np.allclose(polyline_distance([[3.0, 4.0]], [[0.0, 0.0]]), [5.0])
