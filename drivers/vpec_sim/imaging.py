"""Imaging: what a real camera and its calibration do to a picture the renderer drew exact.

The renderer draws a noise-free pinhole image whose surface homography is exact. A camera a
user buys bends straight lines (lens distortion, which the user undistorts with a calibration
that is itself a little off), hunts for exposure and white balance, adds shot and read noise,
compresses its stream to JPEG and smears what moves during the exposure; and its homography
comes from a ChArUco board laid on the table by hand and found to a fraction of a pixel.
:class:`ImagingProfile` holds the ranges of these for one kind of camera (``usb``,
``realsense``); :func:`draw_imaging` draws one camera's :class:`Imaging` from them, seeded; and
:class:`ImagingPipeline` applies it to each frame, deterministically (the frame's noise is
seeded by the draw's seed and the frame's index). The figures and where they come from are in
docs/simulation.md (Imaging).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from vpec_skills.calibration import REFERENCE_BOARD
from vpec_skills.errors import InvalidInputError
from vpec_skills.types import FloatArray

Range = tuple[float, float]


@dataclass(frozen=True)
class ImagingProfile:
    """The ranges one kind of camera's imaging is drawn from (uniform unless said).

    Attributes:
        name: the profile's name.
        k1, k2: radial distortion coefficients (OpenCV's model, normalised coordinates).
        tangential: standard deviation of p1 and p2.
        undistort: the frames are undistorted through the calibration before use.
        calibration_error: relative standard deviation of the calibrated k1, k2 (and absolute
            one of p1, p2, scaled by ``tangential``) against the true ones.
        exposure_ev: the camera's exposure offset (EV, log2 of the gain) for a sequence.
        exposure_drift_ev: amplitude (EV) of the auto exposure's slow hunting.
        white_balance: standard deviation of the red and blue gains against green.
        white_balance_drift: amplitude of their slow drift (fraction).
        drift_period_s: period of the drifts (s).
        read_noise_dn: read noise (8-bit digital numbers, standard deviation).
        shot_noise_dn: shot noise variance per digital number of signal.
        jpeg_quality: JPEG quality of the stream (None: an uncompressed stream).
        exposure_s: exposure time (s): motion blur of what moves.
        corner_noise_px: standard deviation of each ChArUco corner's detected position.
        board_offset_m: standard deviation of the board's placement on the surface, per axis.
        board_angle_rad: standard deviation of the board's placement angle.
    """

    name: str
    k1: Range
    k2: Range
    tangential: float
    undistort: bool
    calibration_error: float
    exposure_ev: Range
    exposure_drift_ev: float
    white_balance: float
    white_balance_drift: float
    drift_period_s: Range
    read_noise_dn: Range
    shot_noise_dn: Range
    jpeg_quality: tuple[int, int] | None
    exposure_s: Range
    corner_noise_px: float
    board_offset_m: float
    board_angle_rad: float


PROFILES: dict[str, ImagingProfile] = {
    "usb": ImagingProfile(
        name="usb", k1=(-0.05, 0.15), k2=(-0.3, 0.1), tangential=0.001, undistort=True,
        calibration_error=0.1, exposure_ev=(-0.6, 0.4), exposure_drift_ev=0.1,
        white_balance=0.05, white_balance_drift=0.02, drift_period_s=(2.0, 8.0),
        read_noise_dn=(1.0, 3.0), shot_noise_dn=(0.03, 0.12), jpeg_quality=(70, 92),
        exposure_s=(0.008, 0.033), corner_noise_px=0.3, board_offset_m=0.001,
        board_angle_rad=math.radians(0.5),
    ),
    "realsense": ImagingProfile(
        name="realsense", k1=(-0.06, 0.02), k2=(-0.05, 0.08), tangential=0.0005,
        undistort=True, calibration_error=0.05, exposure_ev=(-0.4, 0.3),
        exposure_drift_ev=0.05, white_balance=0.03, white_balance_drift=0.01,
        drift_period_s=(2.0, 8.0), read_noise_dn=(0.8, 2.0), shot_noise_dn=(0.02, 0.08),
        jpeg_quality=None, exposure_s=(0.005, 0.02), corner_noise_px=0.2,
        board_offset_m=0.001, board_angle_rad=math.radians(0.5),
    ),
}
"""A typical USB webcam (MJPEG stream) and an Intel RealSense D4xx colour stream (uncompressed,
factory-calibrated lens): see docs/simulation.md (Imaging) for where the ranges come from."""

MIXED = "mixed"
"""Not a profile: each camera draws ``usb`` or ``realsense`` at random."""
IMAGING_CHOICES = ("off", *PROFILES, MIXED)


@dataclass(frozen=True)
class Imaging:
    """One camera's drawn imaging (see :class:`ImagingProfile` for each field's meaning).

    ``dist`` is the lens's true distortion (k1, k2, p1, p2, k3) and ``dist_calibrated`` the
    calibration's estimate of it; ``white_balance`` and ``white_balance_drift`` are per channel
    (R, G, B); ``board_offset_m`` and ``board_angle_rad`` are this calibration's placement error.
    """

    profile: str
    seed: int
    dist: tuple[float, ...]
    dist_calibrated: tuple[float, ...]
    undistort: bool
    exposure_ev: float
    exposure_drift_ev: float
    white_balance: tuple[float, float, float]
    white_balance_drift: tuple[float, float, float]
    drift_period_s: float
    drift_phase: float
    read_noise_dn: float
    shot_noise_dn: float
    jpeg_quality: int | None
    exposure_s: float
    corner_noise_px: float
    board_offset_m: tuple[float, float]
    board_angle_rad: float


def profile(name: str) -> ImagingProfile:
    """The profile ``name``, or :class:`InvalidInputError` naming the profiles."""
    if name not in PROFILES:
        raise InvalidInputError(
            f"imaging profile {name!r} is not one of {', '.join(PROFILES)} (or {MIXED})"
        )
    return PROFILES[name]


def draw_imaging(name: str, seed: int | list[int]) -> Imaging:
    """Draw one camera's imaging from profile ``name`` (or ``mixed``), seeded by ``seed``."""
    rng = np.random.default_rng(seed)
    if name == MIXED:
        name = str(rng.choice(sorted(PROFILES)))
    p = profile(name)
    u = rng.uniform
    k1, k2 = u(*p.k1), u(*p.k2)
    p1, p2 = rng.normal(0.0, p.tangential, 2)
    e = p.calibration_error
    cal = (k1 * (1 + rng.normal(0, e)), k2 * (1 + rng.normal(0, e)),
           p1 + rng.normal(0, e * p.tangential), p2 + rng.normal(0, e * p.tangential), 0.0)
    wb = 1.0 + rng.normal(0.0, p.white_balance, 3)
    wb[1] = 1.0
    drift = rng.normal(0.0, p.white_balance_drift, 3)
    drift[1] = 0.0
    q = None if p.jpeg_quality is None else int(rng.integers(p.jpeg_quality[0],
                                                              p.jpeg_quality[1] + 1))
    return Imaging(
        profile=name, seed=int(rng.integers(2**31)),
        dist=(float(k1), float(k2), float(p1), float(p2), 0.0),
        dist_calibrated=tuple(float(c) for c in cal), undistort=p.undistort,
        exposure_ev=float(u(*p.exposure_ev)), exposure_drift_ev=p.exposure_drift_ev,
        white_balance=(float(wb[0]), 1.0, float(wb[2])),
        white_balance_drift=(float(drift[0]), 0.0, float(drift[2])),
        drift_period_s=float(u(*p.drift_period_s)), drift_phase=float(u(0, 2 * math.pi)),
        read_noise_dn=float(u(*p.read_noise_dn)), shot_noise_dn=float(u(*p.shot_noise_dn)),
        jpeg_quality=q, exposure_s=float(u(*p.exposure_s)), corner_noise_px=p.corner_noise_px,
        board_offset_m=(float(rng.normal(0, p.board_offset_m)),
                        float(rng.normal(0, p.board_offset_m))),
        board_angle_rad=float(rng.normal(0, p.board_angle_rad)),
    )


class ImagingPipeline:
    """One camera's imaging applied to its renders, and the calibration a user would get.

    Args:
        imaging: the drawn imaging.
        K, R, t: the renderer's exact pinhole camera (OpenCV convention).
        width, height: image size (px).
        board_centre: where the board's centre is meant to lie on the surface (m).
    """

    def __init__(self, imaging: Imaging, K: FloatArray, R: FloatArray, t: FloatArray,
                 width: int, height: int, board_centre: tuple[float, float]) -> None:
        self.imaging = imaging
        self.K = np.asarray(K, np.float64)
        self.R, self.t = np.asarray(R, np.float64), np.asarray(t, np.float64)
        self.size = (int(width), int(height))
        self.dist = np.asarray(imaging.dist, np.float64)
        self.dist_cal = np.asarray(imaging.dist_calibrated, np.float64)
        w, h = self.size
        grid = np.stack(np.meshgrid(np.arange(w), np.arange(h)), -1).reshape(-1, 1, 2)
        src = cv2.undistortPoints(grid.astype(np.float64), self.K, self.dist, P=self.K)
        self._lens = src.reshape(h, w, 2).astype(np.float32)
        self._undistort: tuple[np.ndarray, np.ndarray] | None = None
        if imaging.undistort:
            self._undistort = cv2.initUndistortRectifyMap(
                self.K, self.dist_cal, None, self.K, self.size, cv2.CV_32FC1)
        self.homography = self._calibrated_homography(board_centre)

    @property
    def calibrated_dist(self) -> FloatArray:
        """The distortion the frames still carry by the calibration's account: none once
        undistorted, else the calibrated coefficients."""
        return np.zeros(5) if self.imaging.undistort else self.dist_cal.copy()

    def project(self, points_world: FloatArray) -> FloatArray:
        """Where world points (N, 3) land in the processed image (N, 2), px."""
        P = np.asarray(points_world, np.float64).reshape(-1, 3)
        rvec = cv2.Rodrigues(self.R)[0]
        uv, _ = cv2.projectPoints(P, rvec, self.t, self.K, self.dist)
        if self.imaging.undistort:
            uv = cv2.undistortPoints(uv, self.K, self.dist_cal, P=self.K)
        return np.asarray(uv.reshape(-1, 2), np.float64)

    def _calibrated_homography(self, centre: tuple[float, float]) -> FloatArray:
        """The surface homography a ChArUco calibration fits: the board's corners, laid at
        ``centre`` off by the drawn placement error, seen through the lens (and the
        undistortion) and found with the drawn corner noise, fitted to where the board was
        meant to lie."""
        im = self.imaging
        board = REFERENCE_BOARD.corners_m()
        meant = board - board.mean(axis=0) + np.asarray(centre)
        c, s = math.cos(im.board_angle_rad), math.sin(im.board_angle_rad)
        lay = (meant - centre) @ np.array([[c, s], [-s, c]]) + centre + im.board_offset_m
        seen = self.project(np.column_stack([lay, np.zeros(len(lay))]))
        rng = np.random.default_rng([im.seed, 0xCA1])
        seen = seen + rng.normal(0.0, im.corner_noise_px, seen.shape)
        H, _ = cv2.findHomography(meant, seen, 0)
        if H is None:
            raise InvalidInputError("the board's corners do not fit a homography")
        return np.asarray(H / H[2, 2], np.float64)

    def gains(self, time_s: float) -> np.ndarray:
        """The linear-light (R, G, B) gain at ``time_s``: exposure times white balance."""
        im = self.imaging
        wave = math.sin(2 * math.pi * time_s / im.drift_period_s + im.drift_phase)
        ev = im.exposure_ev + im.exposure_drift_ev * wave
        wb = np.asarray(im.white_balance) + np.asarray(im.white_balance_drift) * wave
        return np.asarray(2.0**ev * wb, np.float32)

    def apply(self, image: np.ndarray, time_s: float, index: int) -> np.ndarray:
        """The processed RGB uint8 image of ``image`` (an exact render), frame ``index`` taken
        at ``time_s``: lens and undistortion, exposure and white balance, noise, JPEG."""
        im = self.imaging
        img = cv2.remap(image, self._lens[..., 0], self._lens[..., 1], cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_REPLICATE)
        if self._undistort is not None:
            img = cv2.remap(img, *self._undistort, cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_REPLICATE)
        lin = (img.astype(np.float32) / 255.0) ** 2.2 * self.gains(time_s)
        dn = 255.0 * np.clip(lin, 0.0, 1.0) ** (1 / 2.2)
        rng = np.random.default_rng([im.seed, int(index)])
        sigma = np.sqrt(im.read_noise_dn**2 + im.shot_noise_dn * dn)
        dn += sigma * rng.standard_normal(dn.shape, dtype=np.float32)
        out: np.ndarray = np.clip(dn + 0.5, 0, 255).astype(np.uint8)
        if im.jpeg_quality is not None:
            ok, buf = cv2.imencode(".jpg", out[..., ::-1],
                                   [cv2.IMWRITE_JPEG_QUALITY, im.jpeg_quality])
            back = cv2.imdecode(buf, cv2.IMREAD_COLOR) if ok else None
            if back is not None:
                out = np.ascontiguousarray(np.asarray(back)[..., ::-1])
        return out
