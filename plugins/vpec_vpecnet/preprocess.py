"""VPEC's preprocessing as one affine map: frame pixels -> network crop pixels, and back.

VPEC crops the image to the sensor's bounding box widened to the network's 480:384 aspect and
grown by a margin (``VAL_SCALE`` 1.1), resizes it, scales RGB to [0, 1] and normalises with the
ImageNet mean and std. Here the crop is an affine map ``A`` (a uniform scale and a shift, plus a
rotation when augmenting), so the crop may reach past the frame's edges, training augmentation
is the same code path, and the network's output maps back into the frame's own pixels exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
import torch

from vpec_skills.errors import InvalidInputError
from vpec_skills.pressure import pixel_area_map
from vpec_skills.types import (
    FloatArray,
    Frame,
    PressureImage,
    UInt8Array,
    apply_homography,
    check_homography,
)

IMAGENET_MEAN = np.array([0.485, 0.456, 0.406], dtype=np.float32)
IMAGENET_STD = np.array([0.229, 0.224, 0.225], dtype=np.float32)

SENSOR_PITCH = 0.00125
SENSOR_SHAPE = (105, 185)

VAL_SCALE = 1.1
"""VPEC's crop margin: the crop spans 1.1 x the surface region's (aspect-corrected) box."""


def surface_region(
    pitch: float = SENSOR_PITCH, shape: tuple[int, int] = SENSOR_SHAPE
) -> FloatArray:
    """Corners (4, 2) in surface metres of the region the network looks at: the sensor area."""
    w, h = shape[1] * pitch, shape[0] * pitch
    return np.array([[w, 0.0], [w, h], [0.0, h], [0.0, 0.0]], dtype=np.float64)


@dataclass(frozen=True)
class Crop:
    """A frame -> network-input affine map.

    Attributes:
        A: 3x3 affine matrix mapping frame pixels (u, v) to crop pixels.
        size: (width, height) of the crop, the network's input size.
        frame_size: (width, height) of the frame it was made for.
    """

    A: FloatArray
    size: tuple[int, int]
    frame_size: tuple[int, int]

    @property
    def A2(self) -> FloatArray:  # noqa: N802 - OpenCV's 2x3 form of A
        """The 2x3 form OpenCV's warpAffine takes."""
        return np.asarray(self.A[:2], dtype=np.float64)

    def frame_to_crop(self, uv: npt.ArrayLike) -> FloatArray:
        """Map frame pixels (N, 2) to crop pixels."""
        return apply_homography(self.A, uv)

    def crop_to_frame(self, uv: npt.ArrayLike) -> FloatArray:
        """Map crop pixels (N, 2) to frame pixels."""
        return apply_homography(np.linalg.inv(self.A), uv)

    def surface_homography(self, homography: npt.ArrayLike) -> FloatArray:
        """The surface -> crop homography, given the frame's surface -> frame one."""
        H = self.A @ np.asarray(homography, dtype=np.float64)
        return np.asarray(H / H[2, 2], dtype=np.float64)


def crop_for(
    homography: npt.ArrayLike,
    frame_size: tuple[int, int],
    size: tuple[int, int],
    region: npt.ArrayLike | None = None,
    scale: float = VAL_SCALE,
    rotation_deg: float = 0.0,
    translate: tuple[float, float] = (0.0, 0.0),
) -> Crop:
    """The crop around the surface region as VPEC makes it, with optional augmentation.

    Args:
        homography: surface (m) -> frame (px).
        frame_size: the frame's (width, height).
        size: the network input (width, height).
        region: surface corners (N, 2) in metres; default the sensor area.
        scale: the crop's size relative to the region's aspect-corrected box (larger = zoomed
            out); VPEC uses 1.1 at test time and U(1.0, 1.2) when training.
        rotation_deg: rotate the image content about the crop centre (augmentation).
        translate: shift the crop centre by this fraction of the half-span in x and y.
    """
    H = check_homography(homography)
    pts = apply_homography(H, surface_region() if region is None else region)
    if not np.all(np.isfinite(pts)):
        raise InvalidInputError("the surface region does not map into the image")
    W, Hh = size
    theta = np.deg2rad(rotation_deg)
    c, s = np.cos(theta), np.sin(theta)
    centre_frame = (pts.min(axis=0) + pts.max(axis=0)) / 2.0
    # Rotate the region's corners about their centre, then take the box (VPEC's order).
    R = np.array([[c, -s], [s, c]])
    rp = (pts - centre_frame) @ R.T
    lo, hi = rp.min(axis=0), rp.max(axis=0)
    mid = (lo + hi) / 2.0
    span_x, span_y = (hi[0] - lo[0]) / 2.0, (hi[1] - lo[1]) / 2.0
    aspect = W / Hh
    if span_x / aspect > span_y:
        span_y = span_x / aspect
    else:
        span_x = span_y * aspect
    if span_x <= 0:
        raise InvalidInputError("the surface region is degenerate in the image")
    mid = mid + np.array([translate[0] * span_x, translate[1] * span_y])
    span_x *= scale
    k = W / (2.0 * span_x)
    # frame -> rotated frame (about centre_frame) -> crop pixels
    T1 = np.array([[1, 0, -centre_frame[0]], [0, 1, -centre_frame[1]], [0, 0, 1]], np.float64)
    Rm = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], np.float64)
    T2 = np.array([[1, 0, -mid[0]], [0, 1, -mid[1]], [0, 0, 1]], np.float64)
    S = np.array([[k, 0, (W - 1) / 2.0], [0, k, (Hh - 1) / 2.0], [0, 0, 1]], np.float64)
    A = S @ T2 @ Rm @ T1
    return Crop(A=A, size=(int(W), int(Hh)), frame_size=(int(frame_size[0]), int(frame_size[1])))


def crop_image(image: UInt8Array, crop: Crop, border: int = cv2.BORDER_REFLECT) -> UInt8Array:
    """The RGB crop (H, W, 3) uint8 the network sees."""
    out = cv2.warpAffine(
        np.ascontiguousarray(image), crop.A2, crop.size, flags=cv2.INTER_LINEAR, borderMode=border
    )
    return np.asarray(out, dtype=np.uint8)


def crop_sensor_pressure(
    pressure: npt.ArrayLike, pitch: float, homography: npt.ArrayLike, crop: Crop
) -> FloatArray:
    """Warp a sensor-grid pressure image straight into crop pixels (values stay pressures)."""
    G = np.array([[pitch, 0, 0.5 * pitch], [0, pitch, 0.5 * pitch], [0, 0, 1]], np.float64)
    M = crop.A @ np.asarray(homography, dtype=np.float64) @ G
    out = cv2.warpPerspective(
        np.asarray(pressure, dtype=np.float32),
        M,
        crop.size,
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0.0,
    )
    return np.asarray(out, dtype=np.float64)


def _normalised_levels() -> npt.NDArray[np.float32]:
    """(3, 256): what each 8-bit level of each channel normalises to, in float32."""
    x = np.arange(256, dtype=np.float32)[:, None] * np.float32(1.0 / 255.0)
    return np.ascontiguousarray(((x - IMAGENET_MEAN) / IMAGENET_STD).T, dtype=np.float32)


_LEVELS = _normalised_levels()


def normalise(rgb: UInt8Array) -> npt.NDArray[np.float32]:
    """RGB uint8 (H, W, 3) -> float32 (3, H, W): [0, 1], then ImageNet mean and std.

    A table lookup per channel plane: the same float32 values as computing it, in one pass.
    """
    img = np.asarray(rgb, dtype=np.uint8)
    out = np.empty((3, *img.shape[:2]), dtype=np.float32)
    for c in range(3):
        np.take(_LEVELS[c], img[:, :, c], out=out[c])
    return out


def frame_crop(frame: Frame, size: tuple[int, int], region: npt.ArrayLike | None = None) -> Crop:
    """The test-time crop for ``frame``; raises if the frame has no homography."""
    if frame.homography is None:
        raise InvalidInputError(
            f"frame from camera {frame.camera!r} has no homography: VPEC-Net needs the camera's "
            "surface calibration to find the region to look at (run `vpec calibrate`, or use a "
            "camera that reports one)"
        )
    return crop_for(frame.homography, frame.size, size, region)


def preprocess(
    frame: Frame, size: tuple[int, int], region: npt.ArrayLike | None = None
) -> tuple[torch.Tensor, Crop]:
    """A frame -> (normalised input tensor (3, H, W), its crop)."""
    crop = frame_crop(frame, size, region)
    return torch.from_numpy(normalise(crop_image(frame.image, crop))), crop


def uncrop(pressure_crop: npt.ArrayLike, crop: Crop) -> FloatArray:
    """Map a crop-space pressure image back into the frame's pixels (zero outside the crop)."""
    p = np.asarray(pressure_crop, dtype=np.float32)
    if (p.shape[1], p.shape[0]) != crop.size:
        p = np.asarray(cv2.resize(p, crop.size, interpolation=cv2.INTER_LINEAR), np.float32)
    out = cv2.warpAffine(
        p,
        crop.A2,
        crop.frame_size,
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0.0,
    )
    return np.asarray(out, dtype=np.float64)


def to_pressure_image(pressure_crop: npt.ArrayLike, crop: Crop, frame: Frame) -> PressureImage:
    """A crop-space pressure (Pa) -> the frame-aligned :class:`PressureImage`."""
    if frame.homography is None:
        raise InvalidInputError("frame has no homography")
    w, h = frame.size
    return PressureImage(
        pressure=np.clip(uncrop(pressure_crop, crop), 0.0, None),
        homography=frame.homography,
        pixel_area=pixel_area_map(frame.homography, w, h),
        timestamp=frame.timestamp,
        camera=frame.camera,
    )
