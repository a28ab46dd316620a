"""The data that flows through vpec-skills: one type per concept, SI units throughout.

Coordinates: image pixels are ``(u, v) = (column, row)``; surface points are metres in the
surface's own frame (x along the sensor's long side, y along its short side, z up). Homographies
map surface -> image; their inverse maps image -> surface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np
import numpy.typing as npt

from vpec_skills.errors import InvalidInputError

Joint = Literal["lift", "arm", "base", "wrist_yaw", "gripper"]
"""Joints every driver understands: lift (m, up), arm (m, out), base (m, forward), wrist_yaw
(rad), gripper (m of fingertip aperture)."""

JOINTS: tuple[Joint, ...] = get_args(Joint)

Gripper = Literal["tendon", "pneumatic"]
"""The two soft grippers of the paper: the Stretch Compliant Gripper and a pneumatic one."""

GRIPPERS: tuple[Gripper, ...] = get_args(Gripper)

FloatArray = npt.NDArray[np.float64]
UInt8Array = npt.NDArray[np.uint8]
BoolArray = npt.NDArray[np.bool_]


def check_joint(joint: str) -> Joint:
    """Return ``joint`` if it names a known joint, else raise an error listing them."""
    if joint not in JOINTS:
        raise InvalidInputError(f"unknown joint {joint!r}; joints are: {', '.join(JOINTS)}")
    return joint  # type: ignore[return-value]


def check_effort_fraction(joint: str, fraction: float) -> float:
    """Return ``fraction`` as a float if it is a valid effort limit (0, 1] for ``joint``."""
    f = float(fraction)
    if not (math.isfinite(f) and 0.0 < f <= 1.0):
        raise InvalidInputError(
            f"effort limit of {joint} must be a fraction in (0, 1], got {fraction}")
    return f


def check_gripper(gripper: str) -> Gripper:
    """Return ``gripper`` if it names a known gripper, else raise an error listing them."""
    if gripper not in GRIPPERS:
        raise InvalidInputError(f"unknown gripper {gripper!r}; grippers are: {', '.join(GRIPPERS)}")
    return gripper  # type: ignore[return-value]


def apply_homography(h: npt.ArrayLike, pts: npt.ArrayLike) -> FloatArray:
    """Map points (N, 2) through the 3x3 homography ``h``."""
    H = np.asarray(h, dtype=np.float64)
    p = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
    ph = np.hstack([p, np.ones((len(p), 1))]) @ H.T
    w = ph[:, 2:3]
    if np.any(np.abs(w) < 1e-15):
        raise InvalidInputError("a point maps to infinity through the homography")
    return ph[:, :2] / w


def check_homography(h: npt.ArrayLike, what: str = "homography") -> FloatArray:
    """Return ``h`` as a finite, invertible 3x3 float array, or raise naming the problem."""
    arr = np.asarray(h, dtype=np.float64)
    if arr.shape != (3, 3):
        raise InvalidInputError(f"{what} must be 3x3, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{what} contains NaN or infinity")
    cond = np.linalg.cond(arr)
    if not np.isfinite(cond) or cond > 1e12:
        raise InvalidInputError(f"{what} cannot be inverted (condition number {cond:.3g})")
    return arr


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics: the 3x3 matrix ``K`` and OpenCV distortion coefficients."""

    K: FloatArray
    dist: FloatArray = field(default_factory=lambda: np.zeros(5))
    width: int = 0
    height: int = 0

    def __post_init__(self) -> None:
        k = np.asarray(self.K, dtype=np.float64)
        if k.shape != (3, 3) or not np.all(np.isfinite(k)) or k[0, 0] <= 0 or k[1, 1] <= 0:
            raise InvalidInputError(f"intrinsics K must be a finite 3x3 with fx, fy > 0, got {k!r}")
        object.__setattr__(self, "K", k)
        object.__setattr__(self, "dist", np.asarray(self.dist, dtype=np.float64).ravel())


@dataclass(frozen=True)
class Frame:
    """One RGB image from a camera.

    Attributes:
        image: RGB, uint8, shape (H, W, 3).
        timestamp: seconds on the camera's clock (the simulated world's clock in the sim).
        camera: name of the camera that took it.
        intrinsics: the camera's intrinsics, when known.
        homography: surface (m) -> image (px) homography, when the camera is calibrated.
    """

    image: UInt8Array
    timestamp: float
    camera: str = "camera"
    intrinsics: CameraIntrinsics | None = None
    homography: FloatArray | None = None

    def __post_init__(self) -> None:
        img = self.image
        if not isinstance(img, np.ndarray):
            raise InvalidInputError(f"frame image must be a numpy array, got {type(img).__name__}")
        if img.dtype != np.uint8:
            raise InvalidInputError(f"frame image must be uint8 RGB, got dtype {img.dtype}")
        if img.ndim != 3 or img.shape[2] != 3:
            raise InvalidInputError(f"frame image must have shape (H, W, 3), got {img.shape}")
        if img.shape[0] == 0 or img.shape[1] == 0:
            raise InvalidInputError(f"frame image is empty: shape {img.shape}")
        if not np.isfinite(self.timestamp):
            raise InvalidInputError(f"frame timestamp must be finite, got {self.timestamp}")
        if self.homography is not None:
            object.__setattr__(self, "homography", check_homography(self.homography))

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return int(self.image.shape[1]), int(self.image.shape[0])


@dataclass(frozen=True)
class PressureImage:
    """Per-pixel pressure aligned with a frame.

    Attributes:
        pressure: Pa, float, shape (H, W), the same size as the frame it was estimated from.
        homography: surface (m) -> image (px) homography of that frame.
        pixel_area: surface area (m^2) each pixel covers, shape (H, W).
        timestamp: the frame's timestamp (s).
        camera: the frame's camera name.
        force_std: the estimator's uncertainty (standard deviation, N) of :attr:`force`, from
            its force calibration; None when it does not know (the filter then uses its
            configured ``force_std``).
    """

    pressure: FloatArray
    homography: FloatArray
    pixel_area: FloatArray
    timestamp: float
    camera: str = "camera"
    force_std: float | None = None

    def __post_init__(self) -> None:
        p = np.asarray(self.pressure, dtype=np.float64)
        if p.ndim != 2 or p.size == 0:
            raise InvalidInputError(f"pressure must be a non-empty 2-D array, got shape {p.shape}")
        a = np.asarray(self.pixel_area, dtype=np.float64)
        if a.shape != p.shape:
            raise InvalidInputError(f"pixel_area shape {a.shape} differs from pressure {p.shape}")
        object.__setattr__(self, "pressure", p)
        object.__setattr__(self, "pixel_area", a)
        object.__setattr__(self, "homography", check_homography(self.homography))
        if self.force_std is not None and not (math.isfinite(self.force_std)
                                               and self.force_std > 0):
            raise InvalidInputError(f"force_std must be positive and finite, got {self.force_std}")

    @property
    def force(self) -> float:
        """Total normal force (N): sum of pressure times area, NaNs counted as zero."""
        return float(np.nansum(self.pressure * self.pixel_area))

    def image_to_surface(self, uv: npt.ArrayLike) -> FloatArray:
        """Map image points (N, 2) in pixels to surface points (N, 2) in metres."""
        return apply_homography(np.linalg.inv(self.homography), uv)

    def surface_to_image(self, xy: npt.ArrayLike) -> FloatArray:
        """Map surface points (N, 2) in metres to image points (N, 2) in pixels."""
        return apply_homography(self.homography, xy)


@dataclass(frozen=True)
class SensorFrame:
    """One frame of a planar pressure sensor (e.g. a Sensel Morph).

    Attributes:
        pressure: Pa, shape (rows, cols); row 0 is the sensor's y = 0 edge.
        pitch: taxel pitch in metres.
        timestamp: seconds.
    """

    pressure: FloatArray
    pitch: float
    timestamp: float

    @property
    def force(self) -> float:
        """Total normal force (N)."""
        return float(np.sum(self.pressure) * self.pitch**2)

    @property
    def size_m(self) -> tuple[float, float]:
        """Active area (width, height) in metres."""
        rows, cols = self.pressure.shape
        return cols * self.pitch, rows * self.pitch


@dataclass(frozen=True)
class Detection:
    """An object found in a frame.

    Attributes:
        label: what it is ("penny").
        centroid: (u, v) in pixels.
        score: confidence in [0, 1].
        mask: boolean (H, W) mask of its pixels, when the detector segments.
        box: (u_min, v_min, u_max, v_max) in pixels.
    """

    label: str
    centroid: tuple[float, float]
    score: float = 1.0
    mask: BoolArray | None = None
    box: tuple[float, float, float, float] | None = None


@dataclass(frozen=True)
class Track:
    """A filtered 2-D point track in image pixels (a fingertip peak)."""

    position: tuple[float, float]
    velocity: tuple[float, float]
    age: int = 0
    missed: int = 0


@dataclass(frozen=True)
class PressureState:
    """The filtered view of pressure that skills read.

    Attributes:
        timestamp: time of the latest frame (s).
        force: filtered total normal force (N).
        force_rate: its rate of change (N/s).
        raw_force: the latest unfiltered force (N), NaN when the last frame was dropped.
        contact: contact on/off with hysteresis.
        cop: centre of pressure (u, v) in pixels, None without contact.
        peak_max: the image position of the pressure maximum, None without contact.
        left: the left fingertip track (smaller u), None until seen.
        right: the right fingertip track, None until seen.
        frame_age: seconds since the last frame that carried a measurement.
        homography: surface -> image homography of the frames in use.
        force_std: standard deviation of ``force`` (N) where the sense states one, else NaN.
        sense: which force sense made ``force``: "vision" (the pressure filter alone),
            "mechanics" or "fused" (:mod:`vpec_skills.fusion`).
    """

    timestamp: float
    force: float
    force_rate: float
    raw_force: float
    contact: bool
    cop: tuple[float, float] | None = None
    peak_max: tuple[float, float] | None = None
    left: Track | None = None
    right: Track | None = None
    frame_age: float = 0.0
    homography: FloatArray | None = None
    force_std: float = math.nan
    sense: str = "vision"

    @property
    def fingertip_mean(self) -> tuple[float, float] | None:
        """Mean of the two fingertip tracks, or the one there is, or None."""
        pts = [t.position for t in (self.left, self.right) if t is not None]
        if not pts:
            return None
        return float(np.mean([p[0] for p in pts])), float(np.mean([p[1] for p in pts]))


@dataclass(frozen=True)
class RobotState:
    """What a driver reports.

    Attributes:
        timestamp: seconds on the driver's clock.
        positions: joint -> position (m, or rad for wrist_yaw; gripper = aperture in m).
        efforts: joint -> effort as a signed fraction of that joint's effort limit (1.0 = limit).
        faults: active fault flags, e.g. {"lift:effort_limit", "runstop"}.
        moving: whether any joint is still moving toward a target.
    """

    timestamp: float
    positions: dict[str, float]
    efforts: dict[str, float]
    faults: frozenset[str] = frozenset()
    moving: bool = False

    @property
    def ok(self) -> bool:
        """True when no fault is active."""
        return not self.faults


@dataclass(frozen=True)
class GroundTruth:
    """What a simulated world knows and a real robot does not (for tests and experiments).

    Attributes:
        timestamp: simulated time (s).
        force: total normal force of the gripper on the surface (N).
        pressure: the surface pressure field, when available.
        fingertips: fingertip contact points on the surface (m), one row per tip in contact.
        cop: centre of pressure on the surface (m), None without contact.
        objects: object name -> (x, y, z, yaw) pose in the surface frame (m, rad).
        held: object name -> whether the gripper holds it off the surface.
    """

    timestamp: float
    force: float
    pressure: SensorFrame | None = None
    fingertips: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    cop: tuple[float, float] | None = None
    objects: dict[str, tuple[float, float, float, float]] = field(default_factory=dict)
    held: dict[str, bool] = field(default_factory=dict)
