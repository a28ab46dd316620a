"""Projecting the robot's points through a calibrated frame (vpec_skills.silhouette)."""

from __future__ import annotations

import numpy as np
import pytest

from vpec_skills.errors import InvalidInputError
from vpec_skills.silhouette import camera_pose, fingertip_silhouette, project
from vpec_skills.types import CameraIntrinsics, Frame, apply_homography

K = np.array([[400.0, 0, 160], [0, 400.0, 120], [0, 0, 1]])


def _camera() -> tuple[np.ndarray, np.ndarray]:
    """A camera 0.4 m over the surface, tilted 30 degrees about x, looking down at it."""
    a = np.radians(30.0)
    R = np.array([[1.0, 0, 0], [0, -np.cos(a), -np.sin(a)], [0, np.sin(a), -np.cos(a)]])
    centre = np.array([0.1, -0.2, 0.4])
    return R, -R @ centre


def _frame() -> Frame:
    R, t = _camera()
    H = K @ np.column_stack([R[:, 0], R[:, 1], t])
    return Frame(np.zeros((240, 320, 3), np.uint8), 0.0,
                 intrinsics=CameraIntrinsics(K, width=320, height=240), homography=-2.5 * H)


def test_the_pose_comes_back_from_the_homography_whatever_its_scale() -> None:
    R, t = _camera()
    f = _frame()
    assert f.homography is not None
    R2, t2 = camera_pose(K, f.homography)
    np.testing.assert_allclose(R2, R, atol=1e-9)
    np.testing.assert_allclose(t2, t, atol=1e-9)


def test_surface_points_project_as_the_homography_and_raised_ones_as_the_camera() -> None:
    f = _frame()
    assert f.homography is not None
    xy = np.array([[0.1, 0.05], [0.15, 0.1]])
    on = project(f, np.column_stack([xy, np.zeros(2)]))
    assert on == pytest.approx(apply_homography(f.homography, xy), abs=1e-6)
    R, t = _camera()
    p = np.array([0.1, 0.05, 0.05])
    c = K @ (R @ p + t)
    assert project(f, p)[0] == pytest.approx(c[:2] / c[2], abs=1e-6)
    with pytest.raises(InvalidInputError, match="intrinsics"):
        project(Frame(f.image, 0.0, homography=f.homography), p)


def test_the_silhouette_covers_the_fingertips_and_nothing_far_from_them() -> None:
    f = _frame()
    tips = [(0.08, 0.05, 0.02), (0.12, 0.05, 0.02)]
    m = fingertip_silhouette(f, tips, 0.008, 0.01)
    for tip in tips:
        u, v = np.round(project(f, tip)[0]).astype(int)
        assert m[v, u]
    u, v = np.round(project(f, (0.1, 0.12, 0.0))[0]).astype(int)
    assert not m[v, u] and 0 < m.sum() < m.size / 10
    assert not fingertip_silhouette(Frame(f.image, 0.0), tips, 0.008, 0.01).any()
