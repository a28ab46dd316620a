"""Imaging: deterministic, the lens and its undistortion where the projection says, the
calibration's homography off only by what was drawn, exposure, white balance and JPEG."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest
from vpec_sim.imaging import PROFILES, Imaging, ImagingPipeline, draw_imaging
from vpec_sim.scene import SENSOR_H, SENSOR_W

from vpec_skills.errors import InvalidInputError
from vpec_skills.types import apply_homography

W, H = 320, 256
CENTRE = (SENSOR_W / 2, SENSOR_H / 2)


def _camera() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A pinhole camera 0.5 m from the sensor's centre, 45 degrees up, looking at it."""
    target = np.array([*CENTRE, 0.0])
    pos = target + 0.5 * np.array([math.cos(math.radians(45)) * -0.6,
                                   math.cos(math.radians(45)) * 0.8, math.sin(math.radians(45))])
    f = target - pos
    f /= np.linalg.norm(f)
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    R = np.stack([right, np.cross(f, right), f])
    fpx = 0.5 * H / math.tan(math.radians(17))
    K = np.array([[fpx, 0, (W - 1) / 2], [0, fpx, (H - 1) / 2], [0, 0, 1.0]])
    return K, R, -R @ pos


def _quiet(im: Imaging, **kw: object) -> Imaging:
    """``im`` without noise, drift or JPEG (and ``kw`` replaced)."""
    quiet: dict[str, object] = dict(
        read_noise_dn=0.0, shot_noise_dn=0.0, jpeg_quality=None, exposure_ev=0.0,
        exposure_drift_ev=0.0, white_balance=(1.0, 1.0, 1.0),
        white_balance_drift=(0.0, 0.0, 0.0))
    return dataclasses.replace(im, **{**quiet, **kw})  # type: ignore[arg-type]


def _grid() -> np.ndarray:
    xs, ys = np.meshgrid(np.linspace(0.02, SENSOR_W - 0.02, 5),
                         np.linspace(0.02, SENSOR_H - 0.02, 3))
    return np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])


@pytest.mark.parametrize("profile", sorted(PROFILES))
def test_same_draw_same_frame_and_the_noise_moves_with_the_index(profile: str) -> None:
    K, R, t = _camera()
    img = np.full((H, W, 3), 128, np.uint8)
    a = ImagingPipeline(draw_imaging(profile, 4), K, R, t, W, H, CENTRE)
    b = ImagingPipeline(draw_imaging(profile, 4), K, R, t, W, H, CENTRE)
    assert np.array_equal(a.apply(img, 0.5, 3), b.apply(img, 0.5, 3))
    assert not np.array_equal(a.apply(img, 0.5, 3), a.apply(img, 0.5, 4))
    assert np.array_equal(a.homography, b.homography)


def test_a_profile_name_is_checked() -> None:
    with pytest.raises(InvalidInputError, match="usb"):
        draw_imaging("webcam", 0)


@pytest.mark.parametrize("undistort", [True, False])
def test_points_land_where_the_projection_puts_them(undistort: bool) -> None:
    """Dots drawn at their pinhole projections come out of the lens (and the undistortion
    through the slightly wrong calibration) where :meth:`ImagingPipeline.project` says,
    within 0.3 px: pixels away from the pinhole's when passed on distorted, a fraction of a
    pixel once undistorted."""
    K, R, t = _camera()
    im = _quiet(draw_imaging("usb", 1), dist=(0.4, -0.3, 0.001, -0.001, 0.0),
                dist_calibrated=(0.36, -0.27, 0.0008, -0.0012, 0.0), undistort=undistort)
    pipe = ImagingPipeline(im, K, R, t, W, H, CENTRE)
    pts = _grid()
    pin = (pts @ R.T + t) @ K.T
    pin = pin[:, :2] / pin[:, 2:]
    img = np.zeros((H, W, 3), np.uint8)
    for u, v in pin:
        cv2.circle(img, (round(u * 16), round(v * 16)), 3 * 16, (255, 255, 255), -1,
                   cv2.LINE_AA, shift=4)
    out = pipe.apply(img, 0.0, 0)[..., 0]
    n, labels = cv2.connectedComponents((out > 10).astype(np.uint8))
    vs, us = np.indices(out.shape)
    weight = out.astype(float)
    cents = np.array([[(us * weight)[labels == k].sum(), (vs * weight)[labels == k].sum()]
                      / weight[labels == k].sum() for k in range(1, n)])
    want = pipe.project(pts)
    found = np.array([cents[np.argmin(np.linalg.norm(cents - p, axis=1))] for p in want])
    assert np.abs(found - want).max() < 0.3
    shift = np.abs(want - pin).max()
    assert (shift > 1.0) if not undistort else (0.02 < shift < 0.5), shift


def test_the_homography_is_off_only_by_what_was_drawn() -> None:
    """Exact calibration, no corner noise, the board where it was meant: the fitted homography
    maps the sensor within 0.1 px of the undistorted image; a drawn 1 mm placement error and
    0.3 px corner noise move it by a pixel or so, not tens."""
    K, R, t = _camera()
    base = draw_imaging("usb", 2)
    exact = dataclasses.replace(base, dist=(0.0,) * 5, dist_calibrated=(0.0,) * 5,
                                corner_noise_px=0.0, board_offset_m=(0.0, 0.0),
                                board_angle_rad=0.0)
    pts = _grid()
    truth = ImagingPipeline(exact, K, R, t, W, H, CENTRE)
    err = np.linalg.norm(apply_homography(truth.homography, pts[:, :2]) - truth.project(pts),
                         axis=1)
    assert err.max() < 0.1
    off = dataclasses.replace(exact, board_offset_m=(0.001, 0.0), corner_noise_px=0.3)
    pipe = ImagingPipeline(off, K, R, t, W, H, CENTRE)
    err = np.linalg.norm(apply_homography(pipe.homography, pts[:, :2]) - pipe.project(pts),
                         axis=1)
    assert 0.3 < np.median(err) < 5.0


def test_exposure_and_white_balance_scale_the_light() -> None:
    K, R, t = _camera()
    img = np.full((H, W, 3), 100, np.uint8)
    im = _quiet(draw_imaging("usb", 3), exposure_ev=0.5, white_balance=(1.1, 1.0, 0.9))
    out = ImagingPipeline(im, K, R, t, W, H, CENTRE).apply(img, 0.0, 0).reshape(-1, 3).mean(0)
    assert out[1] > 100 * 2 ** (0.5 / 2.2) - 2
    assert out[0] > out[1] > out[2]


def test_jpeg_leaves_blocks_on_a_noisy_picture() -> None:
    K, R, t = _camera()
    img = np.random.default_rng(0).integers(0, 255, (H, W, 3), dtype=np.uint8)
    im = _quiet(draw_imaging("usb", 3))
    raw = ImagingPipeline(im, K, R, t, W, H, CENTRE).apply(img, 0.0, 0)
    jpg = ImagingPipeline(dataclasses.replace(im, jpeg_quality=70), K, R, t, W, H,
                          CENTRE).apply(img, 0.0, 0)
    assert np.abs(raw.astype(int) - jpg.astype(int)).mean() > 3.0
