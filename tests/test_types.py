"""Validation and derived quantities of the core data types."""

from __future__ import annotations

import numpy as np
import pytest

from vpec_skills.errors import InvalidInputError
from vpec_skills.pressure import pixel_area_map
from vpec_skills.types import (
    CameraIntrinsics,
    Frame,
    PressureImage,
    PressureState,
    RobotState,
    SensorFrame,
    Track,
    check_joint,
)

H = np.array([[2000.0, 0, 10], [0, 2000.0, 20], [0, 0, 1]])


def test_frame_accepts_rgb_uint8() -> None:
    f = Frame(np.zeros((4, 6, 3), np.uint8), 0.5, "cam0", homography=H)
    assert f.size == (6, 4)


@pytest.mark.parametrize(
    ("image", "match"),
    [
        (np.zeros((4, 6, 3), np.float32), "uint8"),
        (np.zeros((4, 6), np.uint8), r"\(H, W, 3\)"),
        (np.zeros((4, 6, 4), np.uint8), r"\(H, W, 3\)"),
        (np.zeros((0, 6, 3), np.uint8), "empty"),
        ([[1, 2, 3]], "numpy array"),
    ],
)
def test_frame_rejects_bad_images(image: object, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        Frame(image, 0.0)  # type: ignore[arg-type]


def test_frame_rejects_singular_homography_and_nan_time() -> None:
    with pytest.raises(InvalidInputError, match="cannot be inverted"):
        Frame(np.zeros((2, 2, 3), np.uint8), 0.0, homography=np.ones((3, 3)))
    with pytest.raises(InvalidInputError, match="timestamp"):
        Frame(np.zeros((2, 2, 3), np.uint8), float("nan"))


def test_pressure_image_force_and_surface_mapping() -> None:
    p = np.zeros((40, 50))
    p[5:15, 5:25] = 1000.0
    img = PressureImage(p, H, pixel_area_map(H, 50, 40), 0.0)
    assert img.force == pytest.approx(1000.0 * 200 / 2000.0**2)
    xy = img.image_to_surface([[10.0, 20.0], [2010.0, 20.0]])
    np.testing.assert_allclose(xy, [[0, 0], [1, 0]], atol=1e-12)
    np.testing.assert_allclose(img.surface_to_image(xy), [[10, 20], [2010, 20]])


def test_pressure_image_shape_mismatch() -> None:
    with pytest.raises(InvalidInputError, match="pixel_area shape"):
        PressureImage(np.zeros((4, 4)), H, np.zeros((4, 5)), 0.0)


def test_sensor_frame_force() -> None:
    s = SensorFrame(np.full((105, 185), 1000.0), 0.00125, 0.0)
    assert s.force == pytest.approx(1000.0 * 105 * 185 * 0.00125**2)
    assert s.size_m == pytest.approx((0.23125, 0.13125))


def test_fingertip_mean_and_robot_state() -> None:
    st = PressureState(0.0, 1.0, 0.0, 1.0, True, left=Track((10, 20), (0, 0)),
                       right=Track((30, 40), (0, 0)))
    assert st.fingertip_mean == (20.0, 30.0)
    assert PressureState(0.0, 0.0, 0.0, 0.0, False).fingertip_mean is None
    rs = RobotState(0.0, {"lift": 0.5}, {"lift": 0.1}, frozenset({"runstop"}))
    assert not rs.ok


def test_joint_and_intrinsics_checks() -> None:
    assert check_joint("lift") == "lift"
    with pytest.raises(InvalidInputError, match="joints are"):
        check_joint("elbow")
    with pytest.raises(InvalidInputError, match="fx, fy"):
        CameraIntrinsics(np.zeros((3, 3)))


def test_check_effort_fraction() -> None:
    from vpec_skills.types import check_effort_fraction

    assert check_effort_fraction("lift", 1) == 1.0
    for bad in (0.0, 1.5, float("nan"), -0.1):
        with pytest.raises(InvalidInputError, match="lift"):
            check_effort_fraction("lift", bad)


def test_apply_homography_maps_points_and_refuses_one_at_infinity() -> None:
    from vpec_skills.types import apply_homography

    H = np.array([[2.0, 0.0, 1.0], [0.0, 3.0, -1.0], [0.0, 0.0, 1.0]])
    assert np.allclose(apply_homography(H, [[1.0, 1.0], [0.0, 0.0]]), [[3.0, 2.0], [1.0, -1.0]])
    with pytest.raises(InvalidInputError, match="infinity"):
        apply_homography(np.array([[1.0, 0, 0], [0, 1.0, 0], [1.0, 0, 0]]), [[0.0, 0.0]])
