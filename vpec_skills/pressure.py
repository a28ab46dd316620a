"""Pressure math: VPEC bins, areas through a homography, force, contact, centre of pressure, peaks.

Everything is vectorised numpy and in SI units (Pa, m, m^2, N) except the bin edges, which VPEC
defines in kPa and which are converted here.
"""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np
import numpy.typing as npt

from vpec_skills.errors import InvalidInputError
from vpec_skills.types import FloatArray, check_gripper, check_homography

KPA = 1000.0
"""Pa per kPa."""

CONTACT_THRESHOLD_PA = 1.0 * KPA
"""VPEC's contact threshold (1.0 kPa, both grippers)."""

NUM_CLASSES = 9

BIN_EDGES_KPA: dict[str, FloatArray] = {
    "tendon": np.array([0, 0.5, 1, 2, 4, 8, 16, 32, 64], dtype=np.float64),
    "pneumatic": np.array([0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.6, 3.2, 6.4], dtype=np.float64),
}
"""Lower class edges in kPa, per gripper (VPEC's reference code)."""


def bin_edges(gripper: str) -> FloatArray:
    """Lower class edges for ``gripper`` in Pa."""
    return BIN_EDGES_KPA[check_gripper(gripper)] * KPA


def class_values(gripper: str) -> FloatArray:
    """The pressure (Pa) each class decodes to: 0, midpoints, and t8 + (t8 - t7) / 2."""
    t = bin_edges(gripper)
    mids = (t[1:-1] + t[2:]) / 2.0
    top = t[-1] + (t[-1] - t[-2]) / 2.0
    return np.concatenate([[0.0], mids, [top]])


def pressure_to_class(pressure: npt.ArrayLike, gripper: str) -> npt.NDArray[np.int64]:
    """Class index per element: the highest i with p >= t_i (negative pressure -> class 0)."""
    p = np.asarray(pressure, dtype=np.float64)
    t = bin_edges(gripper)
    idx = np.searchsorted(t, np.nan_to_num(p, nan=0.0), side="right") - 1
    return np.clip(idx, 0, NUM_CLASSES - 1).astype(np.int64)


def class_to_pressure(classes: npt.ArrayLike, gripper: str) -> FloatArray:
    """Pressure (Pa) per class index."""
    c = np.asarray(classes)
    if c.size and (c.min() < 0 or c.max() >= NUM_CLASSES):
        raise InvalidInputError(f"class indices must lie in 0..{NUM_CLASSES - 1}")
    return class_values(gripper)[c.astype(np.int64)]


def pixel_area_map(homography: npt.ArrayLike, width: int, height: int) -> FloatArray:
    """Surface area (m^2) each image pixel covers, for a surface -> image homography.

    Exact for a plane: the area of pixel (u, v)'s square mapped through the inverse homography,
    computed from its four corners with the shoelace formula.
    """
    H = check_homography(homography)
    if width <= 0 or height <= 0:
        raise InvalidInputError(f"image size must be positive, got {width} x {height}")
    Hinv = np.linalg.inv(H)
    us, vs = np.meshgrid(
        np.arange(width + 1, dtype=np.float64) - 0.5, np.arange(height + 1, dtype=np.float64) - 0.5
    )
    ph = np.stack([us, vs, np.ones_like(us)], axis=-1) @ Hinv.T
    w = ph[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        x = ph[..., 0] / w
        y = ph[..., 1] / w
    x0, y0 = x[:-1, :-1], y[:-1, :-1]
    x1, y1 = x[:-1, 1:], y[:-1, 1:]
    x2, y2 = x[1:, 1:], y[1:, 1:]
    x3, y3 = x[1:, :-1], y[1:, :-1]
    area = 0.5 * np.abs(
        (x0 * y1 - x1 * y0) + (x1 * y2 - x2 * y1) + (x2 * y3 - x3 * y2) + (x3 * y0 - x0 * y3)
    )
    behind = (w[:-1, :-1] <= 0) | (w[1:, 1:] <= 0) | (w[:-1, 1:] <= 0) | (w[1:, :-1] <= 0)
    area[behind | ~np.isfinite(area)] = 0.0
    return area.astype(np.float64)


def total_force(pressure: npt.ArrayLike, pixel_area: npt.ArrayLike) -> float:
    """F = sum p * area (N), NaNs counted as zero."""
    return float(np.nansum(np.asarray(pressure) * np.asarray(pixel_area)))


def contact_mask(
    pressure: npt.ArrayLike, threshold: float = CONTACT_THRESHOLD_PA
) -> npt.NDArray[np.bool_]:
    """Pixels whose pressure is at or above ``threshold`` (Pa)."""
    return np.nan_to_num(np.asarray(pressure, dtype=np.float64)) >= threshold


def centre_of_pressure(
    pressure: npt.ArrayLike, weights: npt.ArrayLike | None = None
) -> tuple[float, float] | None:
    """Pressure-weighted centroid (u, v) in pixels; ``weights`` (e.g. pixel areas) make it a
    force-weighted centroid. None when there is no pressure. NaN and negative values count 0."""
    p = np.asarray(pressure, dtype=np.float64)
    p = np.where(p > 0, p, 0.0)
    if weights is not None:
        p = p * np.asarray(weights, dtype=np.float64)
    cols = p.sum(axis=0)
    s = cols.sum()
    if s <= 0:
        return None
    rows = p.sum(axis=1)
    return float(cols @ np.arange(p.shape[1]) / s), float(rows @ np.arange(p.shape[0]) / s)


def find_peaks(
    pressure: npt.ArrayLike,
    threshold: float = CONTACT_THRESHOLD_PA,
    min_distance: int = 20,
    blur: int = 11,
    max_peaks: int = 2,
) -> FloatArray:
    """Local maxima (u, v) of a pressure image, strongest first.

    The image is box-blurred (``blur`` px, as ViPER's demo does) so one fingertip's patch gives
    one peak; peaks closer than ``min_distance`` px to a stronger one are dropped. Only the
    window around pixels at or above ``threshold`` is filtered (a blurred value can pass the
    threshold only there), which gives the same peaks as filtering the whole image.

    Returns:
        Array (K, 3) of (u, v, blurred pressure) with K <= ``max_peaks``.
    """
    p = np.asarray(pressure, dtype=np.float32)
    if p.ndim != 2:
        raise InvalidInputError(f"pressure must be 2-D, got shape {p.shape}")
    hot = p >= threshold
    rows = np.flatnonzero(hot.any(axis=1))
    if rows.size == 0:
        return np.zeros((0, 3))
    cols = np.flatnonzero(hot.any(axis=0))
    k = max(3, 2 * (min_distance // 2) + 1)
    m = max(blur, 1) + k
    r0, r1 = max(0, rows[0] - m), min(p.shape[0], rows[-1] + m + 1)
    c0, c1 = max(0, cols[0] - m), min(p.shape[1], cols[-1] + m + 1)
    win = p[r0:r1, c0:c1]
    win = np.where(win > 0, win, np.float32(0.0))
    if blur > 1:
        win = np.asarray(cv2.blur(win, (blur, blur)), dtype=np.float32)
    dil = cv2.dilate(win, np.ones((k, k), np.uint8))
    cand = np.argwhere((win >= dil) & (win >= threshold))
    if len(cand) == 0:
        return np.zeros((0, 3))
    vals = win[cand[:, 0], cand[:, 1]]
    cand = cand + np.array([r0, c0])
    order = np.argsort(-vals, kind="stable")
    kept: list[tuple[float, float, float]] = []
    for i in order:
        v, u = cand[i]
        if all((u - ku) ** 2 + (v - kv) ** 2 >= min_distance**2 for ku, kv, _ in kept):
            kept.append((float(u), float(v), float(vals[i])))
            if len(kept) >= max_peaks:
                break
    return np.array(kept, dtype=np.float64).reshape(-1, 3)


def warp_to_image(
    surface_pressure: npt.ArrayLike,
    pitch: float,
    homography: npt.ArrayLike,
    width: int,
    height: int,
    interpolation: Literal["linear", "nearest"] = "linear",
) -> FloatArray:
    """Warp a sensor-grid pressure image (rows x cols at ``pitch`` m) into camera pixels.

    Taxel (col, row) centre sits at surface ((col + 0.5) pitch, (row + 0.5) pitch). The values
    stay pressures (Pa), as VPEC warps the kPa image itself.
    """
    H = check_homography(homography)
    grid_to_surface = np.array(
        [[pitch, 0, 0.5 * pitch], [0, pitch, 0.5 * pitch], [0, 0, 1]], dtype=np.float64
    )
    M = H @ grid_to_surface
    flag = cv2.INTER_LINEAR if interpolation == "linear" else cv2.INTER_NEAREST
    out = cv2.warpPerspective(
        np.asarray(surface_pressure, dtype=np.float32),
        M,
        (int(width), int(height)),
        flags=flag,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0.0,
    )
    return out.astype(np.float64)
