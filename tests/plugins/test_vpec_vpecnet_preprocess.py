"""VPEC preprocessing: the crop around the sensor, and the exact way back into frame pixels."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from vpec_vpecnet.preprocess import (
    IMAGENET_MEAN,
    IMAGENET_STD,
    crop_for,
    crop_image,
    crop_sensor_pressure,
    normalise,
    preprocess,
    surface_region,
    to_pressure_image,
    uncrop,
)

from vpec_skills.errors import InvalidInputError
from vpec_skills.pressure import pixel_area_map, warp_to_image
from vpec_skills.types import Frame

W, H = 480, 384
PITCH = 0.00125


def _homography(tilt: float = 0.5, yaw: float = 0.2) -> np.ndarray:
    K = np.array([[400.0, 0, W / 2], [0, 400.0, H / 2], [0, 0, 1]])
    R = cv2.Rodrigues(np.array([np.pi + tilt, 0.0, 0.0]))[0] @ cv2.Rodrigues(
        np.array([0.0, 0.0, yaw])
    )[0]
    centre = np.array([0.115, 0.065, 0.0])
    cam = centre + np.array([0.0, 0.45 * np.sin(tilt), 0.45 * np.cos(tilt)])
    Hm = K @ np.column_stack([R[:, 0], R[:, 1], -R @ cam])
    out: np.ndarray = Hm / Hm[2, 2]
    return out


def _blob(row: int, col: int, kpa: float = 20.0) -> np.ndarray:
    p = np.zeros((105, 185))
    p[row - 6 : row + 6, col - 6 : col + 6] = kpa * 1000
    return p


def test_crop_contains_sensor_with_margin_at_network_aspect() -> None:
    Hm = _homography()
    crop = crop_for(Hm, (W, H), (480, 384))
    corners = crop.frame_to_crop(cv2.perspectiveTransform(surface_region()[None], Hm)[0])
    assert corners.min() > 0
    assert corners[:, 0].max() < 480 and corners[:, 1].max() < 384
    # margin 1.1: the region's box spans 1/1.1 of the crop on its tight axis
    span = corners.max(axis=0) - corners.min(axis=0)
    assert max(span[0] / 480, span[1] / 384) == pytest.approx(1 / 1.1, rel=0.02)


@pytest.mark.parametrize("size", [(480, 384), (240, 192)])
def test_sensor_blob_maps_back_to_the_same_frame_pixels(size: tuple[int, int]) -> None:
    """Pressure warped into the crop, then un-cropped, lies where the oracle puts it."""
    Hm = _homography()
    p = _blob(40, 120)
    crop = crop_for(Hm, (W, H), size)
    in_crop = crop_sensor_pressure(p, PITCH, Hm, crop)
    back = uncrop(in_crop, crop)
    truth = warp_to_image(p, PITCH, Hm, W, H)
    m_back, m_truth = back > 5000, truth > 5000
    iou = (m_back & m_truth).sum() / (m_back | m_truth).sum()
    assert iou > 0.85
    cy, cx = np.argwhere(m_truth).mean(axis=0)
    by, bx = np.argwhere(m_back).mean(axis=0)
    assert abs(cx - bx) < 1.0 and abs(cy - by) < 1.0
    area = pixel_area_map(Hm, W, H)
    assert (back * area).sum() == pytest.approx((truth * area).sum(), rel=0.08)


def test_image_and_pressure_crops_line_up() -> None:
    """A white square drawn where the blob is shows up at the blob's crop pixels."""
    Hm = _homography()
    p = _blob(60, 50)
    truth = warp_to_image(p, PITCH, Hm, W, H)
    img = np.zeros((H, W, 3), np.uint8)
    img[truth > 5000] = 255
    crop = crop_for(Hm, (W, H), (240, 192), rotation_deg=7.0, translate=(0.1, -0.05), scale=1.15)
    ci = crop_image(img, crop)[..., 0] > 127
    cp = crop_sensor_pressure(p, PITCH, Hm, crop) > 5000
    assert (ci & cp).sum() / (ci | cp).sum() > 0.7


def test_preprocess_normalises_and_needs_a_homography() -> None:
    img = np.full((H, W, 3), 255, np.uint8)
    x, _ = preprocess(Frame(img, 0.0, homography=_homography()), (240, 192))
    assert tuple(x.shape) == (3, 192, 240)
    assert float(x[0].mean()) == pytest.approx((1 - IMAGENET_MEAN[0]) / 0.229, rel=1e-4)
    with pytest.raises(InvalidInputError, match="no homography"):
        preprocess(Frame(img, 0.0), (240, 192))


def test_normalise_is_the_computed_normalisation_bit_for_bit() -> None:
    rgb = np.random.default_rng(4).integers(0, 256, (37, 53, 3), dtype=np.uint8)
    x = rgb.astype(np.float32) * np.float32(1.0 / 255.0)
    ref = ((x - IMAGENET_MEAN) / IMAGENET_STD).transpose(2, 0, 1)
    out = normalise(rgb)
    assert out.dtype == np.float32 and out.flags.c_contiguous
    assert np.array_equal(out, ref)


def test_to_pressure_image_force() -> None:
    Hm = _homography()
    p = _blob(50, 90, 10.0)
    frame = Frame(np.zeros((H, W, 3), np.uint8), 1.5, camera="c0", homography=Hm)
    crop = crop_for(Hm, (W, H), (480, 384))
    pimg = to_pressure_image(crop_sensor_pressure(p, PITCH, Hm, crop), crop, frame)
    assert pimg.pressure.shape == (H, W) and pimg.timestamp == 1.5
    assert pimg.force == pytest.approx(p.sum() * PITCH**2, rel=0.08)
