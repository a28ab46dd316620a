"""Pressure math against analytic cases."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from vpec_skills import pressure as P
from vpec_skills.errors import InvalidInputError
from vpec_skills.types import apply_homography


def _tilted_homography() -> np.ndarray:
    """A perspective view of the surface: 3000 px/m, rotated, with real projective terms."""
    surface = np.array([[0, 0], [0.2, 0], [0.2, 0.12], [0, 0.12]], np.float32)
    image = np.array([[80, 60], [560, 90], [520, 420], [120, 380]], np.float32)
    return cv2.getPerspectiveTransform(surface, image).astype(np.float64)


@pytest.mark.parametrize("gripper", ["tendon", "pneumatic"])
def test_bins_round_trip(gripper: str) -> None:
    values = P.class_values(gripper)
    assert np.array_equal(P.pressure_to_class(values, gripper), np.arange(P.NUM_CLASSES))
    edges = P.bin_edges(gripper)
    assert np.array_equal(P.pressure_to_class(edges, gripper), np.arange(P.NUM_CLASSES))
    assert np.array_equal(P.pressure_to_class(edges[1:] - 1e-6, gripper), np.arange(8))


def test_class_values_match_reference() -> None:
    np.testing.assert_allclose(
        P.class_values("tendon") / 1000, [0, 0.75, 1.5, 3, 6, 12, 24, 48, 80]
    )
    np.testing.assert_allclose(P.class_values("pneumatic")[-1] / 1000, 6.4 + 1.6)


def test_negative_and_nan_pressure_are_class_zero() -> None:
    assert P.pressure_to_class([-5.0, np.nan], "tendon").tolist() == [0, 0]


def test_bad_class_and_gripper() -> None:
    with pytest.raises(InvalidInputError, match=r"0\.\.8"):
        P.class_to_pressure([9], "tendon")
    with pytest.raises(InvalidInputError, match="unknown gripper"):
        P.bin_edges("rigid")


def test_uniform_rectangle_force_through_perspective_homography() -> None:
    H = _tilted_homography()
    w, h = 640, 480
    area = P.pixel_area_map(H, w, h)
    # A 5 cm x 3 cm rectangle at 2 kPa, rasterised finely in the image via its exact footprint.
    rect = np.array([[0.05, 0.03], [0.10, 0.03], [0.10, 0.06], [0.05, 0.06]])
    corners = apply_homography(H, rect)
    scale = 16
    mask = np.zeros((h * scale, w * scale), np.uint8)
    cv2.fillPoly(mask, [np.round((corners + 0.5) * scale - 0.5).astype(np.int32)], 1)
    coverage = mask.reshape(h, scale, w, scale).mean(axis=(1, 3))
    p = 2000.0 * coverage
    force = P.total_force(p, area)
    assert force == pytest.approx(2000.0 * 0.05 * 0.03, rel=5e-3)


def test_area_map_sums_to_surface_area_exactly() -> None:
    H = _tilted_homography()
    area = P.pixel_area_map(H, 640, 480)
    surface = np.array([[0, 0], [0.2, 0], [0.2, 0.12], [0, 0.12]])
    img = apply_homography(H, surface)
    # The per-pixel areas must add up to the area of the whole image mapped onto the surface.
    full = np.array([[-0.5, -0.5], [639.5, -0.5], [639.5, 479.5], [-0.5, 479.5]])
    back = apply_homography(np.linalg.inv(H), full)
    x, y = back[:, 0], back[:, 1]
    shoelace = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    assert area.sum() == pytest.approx(shoelace, rel=1e-6)
    assert img.shape == (4, 2)


def test_uniform_pressure_affine_is_exact_to_1e6() -> None:
    H = np.array([[2500.0, 0, 40], [0, 2500.0, 30], [0, 0, 1]])
    area = P.pixel_area_map(H, 200, 100)
    p = np.zeros((100, 200))
    p[20:60, 50:150] = 1500.0
    expected = 1500.0 * (100 / 2500.0) * (40 / 2500.0)
    assert P.total_force(p, area) == pytest.approx(expected, rel=1e-6)


def test_singular_homography_rejected() -> None:
    with pytest.raises(InvalidInputError, match="cannot be inverted"):
        P.pixel_area_map(np.zeros((3, 3)), 10, 10)
    with pytest.raises(InvalidInputError, match="3x3"):
        P.pixel_area_map(np.eye(2), 10, 10)


def test_contact_mask_and_cop() -> None:
    p = np.zeros((50, 80))
    p[10:20, 10:20] = 3000.0
    p[30:40, 60:70] = 1000.0
    m = P.contact_mask(p)
    assert m.sum() == 200
    u, v = P.centre_of_pressure(p)  # type: ignore[misc]
    assert u == pytest.approx((14.5 * 3 + 64.5 * 1) / 4)
    assert v == pytest.approx((14.5 * 3 + 34.5 * 1) / 4)
    assert P.centre_of_pressure(np.zeros((5, 5))) is None


def test_find_peaks_two_fingertips() -> None:
    v, u = np.mgrid[0:120, 0:200]
    p = 8000 * np.exp(-((u - 50) ** 2 + (v - 60) ** 2) / 50.0)
    p += 5000 * np.exp(-((u - 140) ** 2 + (v - 62) ** 2) / 50.0)
    peaks = P.find_peaks(p, threshold=500, min_distance=20, blur=5)
    assert peaks.shape == (2, 3)
    np.testing.assert_allclose(peaks[0, :2], [50, 60], atol=1)
    np.testing.assert_allclose(peaks[1, :2], [140, 62], atol=1)
    assert peaks[0, 2] > peaks[1, 2]


def test_find_peaks_respects_min_distance_and_threshold() -> None:
    p = np.zeros((60, 60))
    p[30, 20] = p[30, 30] = 9000.0
    assert len(P.find_peaks(p, threshold=100, min_distance=15, blur=1)) == 1
    assert len(P.find_peaks(p, threshold=1e5, blur=1)) == 0


def test_warp_to_image_preserves_force() -> None:
    pitch = 0.00125
    sensor = np.zeros((105, 185))
    sensor[40:60, 80:100] = 4000.0
    H = np.array([[3000.0, 0, 20], [0, 3000.0, 40], [0, 0, 1]])
    img = P.warp_to_image(sensor, pitch, H, 720, 480)
    area = P.pixel_area_map(H, 720, 480)
    gt = sensor.sum() * pitch**2
    assert P.total_force(img, area) == pytest.approx(gt, rel=0.02)


def test_find_peaks_window_matches_whole_image_filtering() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        p = np.zeros((120, 160))
        for _ in range(rng.integers(1, 4)):
            u, v = rng.uniform(0, 160), rng.uniform(0, 120)
            vv, uu = np.mgrid[0:120, 0:160]
            p += rng.uniform(2e3, 2e4) * np.exp(-((uu - u) ** 2 + (vv - v) ** 2) / 40.0)
        p += rng.normal(0, 50, p.shape)
        blurred = cv2.blur(np.clip(p, 0, None).astype(np.float32), (7, 7))
        dil = cv2.dilate(blurred, np.ones((15, 15), np.uint8))
        cand = np.argwhere((blurred >= dil) & (blurred >= 1000.0))
        best = cand[np.argsort(-blurred[cand[:, 0], cand[:, 1]], kind="stable")][:1]
        peaks = P.find_peaks(p, threshold=1000.0, min_distance=15, blur=7, max_peaks=3)
        if len(best):
            np.testing.assert_allclose(peaks[0, :2], best[0][::-1])
        else:
            assert len(peaks) == 0
