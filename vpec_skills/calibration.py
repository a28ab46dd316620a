"""Camera calibration with a ChArUco board: intrinsics, board pose, and the surface homography.

The board lies flat on the table (on or beside the pressure sensor). Detecting it gives the
surface (m) -> image (px) homography that estimators and skills need, and, with intrinsics, the
camera's pose. The surface frame is the board's own frame unless told otherwise: origin at the
outer corner of the board's first square (top-left of the printed image), x along its
``squares_x`` side, y along its ``squares_y`` side, metres. ``surface_from_board`` moves that to
the sensor's frame when the board is placed at a known offset from the sensor's corner.

``rvec``/``tvec`` follow OpenCV: they map board coordinates (x, y, 0) into the camera frame
(z forward, y down); the board's z axis points into the table.

The reference board is VPEC/ViPER's: DICT_4X4_1000, 5 x 3 squares of 33.295 mm, 25.35 mm markers.
A calibration is saved as JSON and read back with :func:`load_calibration`.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from vpec_skills.data.sequence import CameraCalibration
from vpec_skills.errors import CalibrationError, InvalidInputError
from vpec_skills.types import FloatArray, Frame, UInt8Array

CALIBRATION_FORMAT = "vpec-skills-calibration"
CALIBRATION_VERSION = 1
DEFAULT_HFOV_DEG = 65.0
"""Horizontal field of view assumed when no intrinsics are given (typical of webcams and the
RealSense D435's colour camera); only used for a single-image pose, with a warning."""


@dataclass(frozen=True)
class CharucoBoard:
    """A ChArUco board's geometry (SI units).

    Attributes:
        squares_x: squares along the board's x side.
        squares_y: squares along its y side.
        square_m: chessboard square side (m).
        marker_m: ArUco marker side (m).
        dictionary: an OpenCV predefined dictionary name, e.g. "DICT_4X4_1000".
        legacy: OpenCV's legacy ChArUco layout (boards made with OpenCV < 4.6 and an even
            number of rows).
    """

    squares_x: int = 5
    squares_y: int = 3
    square_m: float = 0.033295
    marker_m: float = 0.02535
    dictionary: str = "DICT_4X4_1000"
    legacy: bool = False

    def __post_init__(self) -> None:
        if self.squares_x < 2 or self.squares_y < 2:
            raise InvalidInputError(
                f"a ChArUco board needs at least 2 x 2 squares, got {self.squares_x} x "
                f"{self.squares_y}"
            )
        if not 0 < self.marker_m < self.square_m:
            raise InvalidInputError(
                f"marker side ({self.marker_m} m) must be positive and smaller than the square "
                f"side ({self.square_m} m)"
            )
        if not hasattr(cv2.aruco, self.dictionary):
            raise InvalidInputError(
                f"unknown ArUco dictionary {self.dictionary!r}; e.g. DICT_4X4_50, DICT_4X4_1000, "
                "DICT_5X5_100, DICT_6X6_250"
            )

    @property
    def size_m(self) -> tuple[float, float]:
        """The board's chessboard area (width, height) in metres."""
        return self.squares_x * self.square_m, self.squares_y * self.square_m

    def cv_board(self) -> Any:
        """The OpenCV ``cv2.aruco.CharucoBoard``."""
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        b = cv2.aruco.CharucoBoard(
            (self.squares_x, self.squares_y), self.square_m, self.marker_m, d
        )
        b.setLegacyPattern(self.legacy)
        return b

    def corners_m(self) -> FloatArray:
        """The inner chessboard corners (N, 2) on the board (m), indexed by ChArUco id."""
        return np.asarray(self.cv_board().getChessboardCorners(), np.float64)[:, :2]

    def outline_m(self) -> FloatArray:
        """The board's four outer chessboard corners (m): (0,0), (w,0), (w,h), (0,h)."""
        w, h = self.size_m
        return np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]])

    def render(self, px_per_square: int = 200, margin_px: int = 0) -> tuple[UInt8Array, FloatArray]:
        """A printable grey image of the board and the board (m) -> image (px) homography.

        Pixel centres are at integer coordinates (OpenCV's convention).
        """
        w = self.squares_x * px_per_square + 2 * margin_px
        h = self.squares_y * px_per_square + 2 * margin_px
        img = np.asarray(self.cv_board().generateImage((w, h), marginSize=margin_px), np.uint8)
        s = px_per_square / self.square_m
        H = np.array([[s, 0, margin_px - 0.5], [0, s, margin_px - 0.5], [0, 0, 1.0]])
        return img, H

    def to_json(self) -> dict[str, Any]:
        """The board as a JSON-able dict."""
        return {
            "squares_x": self.squares_x,
            "squares_y": self.squares_y,
            "square_m": self.square_m,
            "marker_m": self.marker_m,
            "dictionary": self.dictionary,
            "legacy": self.legacy,
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> CharucoBoard:
        """Parse :meth:`to_json`'s output."""
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})


REFERENCE_BOARD = CharucoBoard()
"""VPEC/ViPER's board: DICT_4X4_1000, 5 x 3 squares of 33.295 mm, 25.35 mm markers."""


@dataclass(frozen=True)
class BoardDetection:
    """ChArUco corners found in one image.

    Attributes:
        corners: (N, 2) sub-pixel image points (px).
        ids: (N,) ChArUco corner ids (index into :meth:`CharucoBoard.corners_m`).
        markers: how many ArUco markers were decoded.
        image_size: (width, height).
    """

    corners: FloatArray
    ids: npt.NDArray[np.int64]
    markers: int
    image_size: tuple[int, int]

    @property
    def count(self) -> int:
        """Number of corners found."""
        return len(self.ids)


def _gray(image: npt.ArrayLike) -> UInt8Array:
    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise InvalidInputError(f"calibration images must be uint8, got {a.dtype}")
    if a.ndim == 3 and a.shape[2] == 3:
        return np.asarray(cv2.cvtColor(a, cv2.COLOR_RGB2GRAY), np.uint8)
    if a.ndim == 2:
        return a
    raise InvalidInputError(f"calibration image must be (H, W) or (H, W, 3), got {a.shape}")


def detect_board(
    image: npt.ArrayLike, board: CharucoBoard = REFERENCE_BOARD, min_corners: int = 4
) -> BoardDetection:
    """Find the board's ChArUco corners in an RGB or grey image.

    Raises:
        CalibrationError: fewer than ``min_corners`` corners were found.
    """
    gray = _gray(image)
    det = cv2.aruco.CharucoDetector(board.cv_board())
    ch_corners, ch_ids, _mk_corners, mk_ids = det.detectBoard(gray)
    markers = 0 if mk_ids is None else len(mk_ids)
    n = 0 if ch_ids is None else len(ch_ids)
    if n < min_corners:
        raise CalibrationError(
            f"found {n} ChArUco corners ({markers} markers) of the {board.squares_x} x "
            f"{board.squares_y} {board.dictionary} board, need at least {min_corners}: is the "
            "whole board in view, flat, lit evenly and printed at the configured size and "
            "dictionary?"
        )
    return BoardDetection(
        corners=np.asarray(ch_corners, np.float64).reshape(-1, 2),
        ids=np.asarray(ch_ids, np.int64).ravel(),
        markers=markers,
        image_size=(int(gray.shape[1]), int(gray.shape[0])),
    )


def guess_intrinsics(width: int, height: int, hfov_deg: float = DEFAULT_HFOV_DEG) -> FloatArray:
    """A rough pinhole K for a camera of unknown calibration: square pixels, centred."""
    f = 0.5 * width / math.tan(math.radians(hfov_deg) / 2.0)
    return np.array([[f, 0, (width - 1) / 2.0], [0, f, (height - 1) / 2.0], [0, 0, 1.0]])


def calibrate_intrinsics(
    detections: Sequence[BoardDetection],
    board: CharucoBoard = REFERENCE_BOARD,
    full_distortion: bool = False,
) -> tuple[FloatArray, FloatArray, float]:
    """Intrinsics from several views of the board.

    Args:
        detections: views of the board at different tilts and distances (3 or more).
        full_distortion: fit k1, k2, p1, p2, k3; otherwise k1, k2 only (safer with few corners).

    Returns:
        K (3x3), dist (5,), RMS reprojection error (px).
    """
    views = [d for d in detections if d.count >= 6]
    if len(views) < 3:
        raise CalibrationError(
            f"intrinsic calibration needs at least 3 views with 6+ corners, got {len(views)}; "
            "photograph the board at several tilts and distances"
        )
    sizes = {d.image_size for d in views}
    if len(sizes) != 1:
        raise CalibrationError(f"calibration images differ in size: {sorted(sizes)}")
    size = sizes.pop()
    corners = board.corners_m()
    obj = [np.column_stack([corners[d.ids], np.zeros(d.count)]).astype(np.float32) for d in views]
    img = [d.corners.astype(np.float32).reshape(-1, 1, 2) for d in views]
    flags = 0 if full_distortion else (cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K3)
    rms, K, dist, _r, _t = cv2.calibrateCamera(obj, img, size, None, None, flags=flags)
    return np.asarray(K, np.float64), np.asarray(dist, np.float64).ravel()[:5], float(rms)


def _pose(
    det: BoardDetection, board: CharucoBoard, K: FloatArray, dist: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    obj = np.column_stack([board.corners_m()[det.ids], np.zeros(det.count)])
    ok, rvec, tvec = cv2.solvePnP(obj, det.corners, K, dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise CalibrationError("could not estimate the board's pose (solvePnP failed)")
    rvec, tvec = cv2.solvePnPRefineLM(obj, det.corners, K, dist, rvec, tvec)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
    err = np.linalg.norm(proj.reshape(-1, 2) - det.corners, axis=1)
    return np.asarray(rvec, np.float64).ravel(), np.asarray(tvec, np.float64).ravel(), err


def surface_transform(
    offset_m: tuple[float, float] = (0.0, 0.0), angle_rad: float = 0.0
) -> FloatArray:
    """The 2-D rigid map board (m) -> surface (m): rotate by ``angle_rad`` then shift."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, offset_m[0]], [s, c, offset_m[1]], [0, 0, 1.0]])


@dataclass(frozen=True)
class CalibrationResult:
    """What :func:`calibrate` found.

    Attributes:
        calibration: intrinsics, pose and the surface (m) -> image (px) homography.
        board: the board used.
        detection: the board's corners in the surface image.
        reprojection_error_px: RMS distance between detected corners and the board's corners
            projected through the estimated pose and intrinsics (px).
        homography_error_px: RMS distance between detected corners and the homography's
            image of the board corners (px).
        max_error_px: the largest single-corner error of the pose projection (px).
        intrinsics_source: "given", "calibrated" or "guessed".
        intrinsics_rms_px: RMS of the intrinsic calibration, when run.
        surface_from_board: board (m) -> surface (m), 3x3.
        warnings: things the user should know (e.g. guessed intrinsics).
    """

    calibration: CameraCalibration
    board: CharucoBoard
    detection: BoardDetection
    reprojection_error_px: float
    homography_error_px: float
    max_error_px: float
    intrinsics_source: str
    intrinsics_rms_px: float | None = None
    surface_from_board: FloatArray = field(default_factory=lambda: np.eye(3))
    warnings: tuple[str, ...] = ()

    def summary(self) -> dict[str, Any]:
        """A JSON-able summary for the CLI."""
        cal = self.calibration
        return {
            "corners": self.detection.count,
            "markers": self.detection.markers,
            "image_size": list(self.detection.image_size),
            "reprojection_error_px": self.reprojection_error_px,
            "max_error_px": self.max_error_px,
            "homography_error_px": self.homography_error_px,
            "intrinsics_source": self.intrinsics_source,
            "intrinsics_rms_px": self.intrinsics_rms_px,
            "K": cal.K.tolist(),
            "dist": cal.dist.tolist(),
            "camera_distance_m": None if cal.tvec is None else float(np.linalg.norm(cal.tvec)),
            "homography": cal.homography.tolist(),
            "warnings": list(self.warnings),
        }


def calibrate(
    surface_image: npt.ArrayLike,
    board: CharucoBoard = REFERENCE_BOARD,
    K: npt.ArrayLike | None = None,
    dist: npt.ArrayLike | None = None,
    intrinsics_images: Sequence[npt.ArrayLike] = (),
    surface_from_board: npt.ArrayLike | None = None,
    hfov_deg: float = DEFAULT_HFOV_DEG,
) -> CalibrationResult:
    """Calibrate one camera from an image of the board lying on the surface.

    Intrinsics come from ``K``/``dist`` when given, else from ``intrinsics_images`` (several views
    of the board, the surface image included), else a rough guess from ``hfov_deg`` with a
    warning: the homography is still exact for an undistorted camera, but the pose is not.

    Returns:
        The calibration, its errors and any warnings.
    """
    det = detect_board(surface_image, board)
    w, h = det.image_size
    warnings: list[str] = []
    rms: float | None = None
    if K is not None:
        Km = np.asarray(K, np.float64)
        if Km.shape != (3, 3):
            raise InvalidInputError(f"K must be 3x3, got {Km.shape}")
        dm = np.zeros(5) if dist is None else np.asarray(dist, np.float64).ravel()
        source = "given"
    elif intrinsics_images:
        views = [det]
        for i, im in enumerate(intrinsics_images):
            try:
                views.append(detect_board(im, board, min_corners=6))
            except CalibrationError as exc:
                warnings.append(f"intrinsics image {i} skipped: {exc}")
        Km, dm, rms = calibrate_intrinsics(views, board)
        source = "calibrated"
        if rms > 1.0:
            warnings.append(f"intrinsic calibration RMS is {rms:.2f} px (> 1 px): add more views")
    else:
        Km, dm = guess_intrinsics(w, h, hfov_deg), np.zeros(5)
        source = "guessed"
        warnings.append(
            f"no intrinsics given: assumed a {hfov_deg:.0f} deg horizontal field of view and no "
            "distortion. The surface homography is fitted directly and stays usable, but the "
            "camera pose and distance are rough; pass --intrinsics or several board images"
        )
    rvec, tvec, err = _pose(det, board, Km, dm)
    if det.count < 6:
        warnings.append(f"only {det.count} corners found; the fit is weakly constrained")
    board_pts = board.corners_m()[det.ids]
    H_board, _ = cv2.findHomography(board_pts, det.corners, 0)
    if H_board is None:
        raise CalibrationError("could not fit the surface homography to the board's corners")
    H_board = H_board / H_board[2, 2]
    from vpec_skills.types import apply_homography

    herr = np.linalg.norm(apply_homography(H_board, board_pts) - det.corners, axis=1)
    S = np.eye(3) if surface_from_board is None else np.asarray(surface_from_board, np.float64)
    H_surface = H_board @ np.linalg.inv(S)
    cal = CameraCalibration(
        K=Km,
        homography=H_surface / H_surface[2, 2],
        width=w,
        height=h,
        dist=dm,
        rvec=rvec,
        tvec=tvec,
    )
    perr = float(np.sqrt(np.mean(err**2)))
    if perr > 1.0:
        warnings.append(
            f"pose reprojection error is {perr:.2f} px (> 1 px): the intrinsics or the board's "
            "flatness/size may be off"
        )
    return CalibrationResult(
        calibration=cal,
        board=board,
        detection=det,
        reprojection_error_px=perr,
        homography_error_px=float(np.sqrt(np.mean(herr**2))),
        max_error_px=float(err.max()),
        intrinsics_source=source,
        intrinsics_rms_px=rms,
        surface_from_board=S,
        warnings=tuple(warnings),
    )


def save_calibration(path: str | os.PathLike[str], result: CalibrationResult) -> Path:
    """Write the calibration JSON that :func:`load_calibration` reads; returns the path."""
    p = Path(path).expanduser()
    doc = {
        "format": CALIBRATION_FORMAT,
        "version": CALIBRATION_VERSION,
        "camera": result.calibration.to_json(),
        "board": result.board.to_json(),
        "surface_from_board": np.asarray(result.surface_from_board).tolist(),
        **{k: v for k, v in result.summary().items() if k not in ("K", "dist", "homography")},
    }
    if p.parent and not p.parent.exists():
        p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(p.suffix + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2), encoding="utf-8")
    os.replace(tmp, p)
    return p


def load_calibration(path: str | os.PathLike[str], camera: int = 0) -> CameraCalibration:
    """Read a camera calibration: our calibration JSON, a bare CameraCalibration entry, or camera
    ``camera`` of a VPEC sequence's metadata.json (or its folder)."""
    p = Path(path).expanduser()
    if p.is_dir():
        p = p / "metadata.json"
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CalibrationError(
            f"calibration file {p} does not exist; run `vpec calibrate`"
        ) from None
    except (OSError, json.JSONDecodeError) as exc:
        raise CalibrationError(f"cannot read calibration {p}: {exc}") from exc
    if not isinstance(doc, dict):
        raise CalibrationError(f"{p} is not a calibration (a JSON object was expected)")
    if doc.get("format") == CALIBRATION_FORMAT:
        entry = doc.get("camera")
    elif "camera_calibrations" in doc:
        entry = doc["camera_calibrations"].get(str(camera))
        if entry is None:
            raise CalibrationError(f"{p} has no calibration for camera {camera}")
    else:
        entry = doc
    if not isinstance(entry, dict):
        raise CalibrationError(f"{p} has no camera calibration entry")
    try:
        return CameraCalibration.from_json(entry)
    except (InvalidInputError, TypeError, AttributeError) as exc:
        raise CalibrationError(f"{p} is not a usable calibration: {exc}") from exc


def attach(frame: Frame, calibration: CameraCalibration | None) -> Frame:
    """``frame`` with the calibration's intrinsics and homography (checked against its size)."""
    if calibration is None:
        return frame
    if frame.size != (calibration.width, calibration.height):
        raise CalibrationError(
            f"frame is {frame.size[0]} x {frame.size[1]} but the calibration was made at "
            f"{calibration.width} x {calibration.height}; recalibrate at this resolution"
        )
    return Frame(
        image=frame.image,
        timestamp=frame.timestamp,
        camera=frame.camera,
        intrinsics=calibration.intrinsics,
        homography=calibration.homography,
    )


def draw_detection(image_rgb: UInt8Array, result: CalibrationResult) -> UInt8Array:
    """The image with detected corners (green) and the board outline through the homography."""
    from vpec_skills.types import apply_homography

    out = np.ascontiguousarray(image_rgb.copy())
    if out.ndim == 2:
        out = np.ascontiguousarray(cv2.cvtColor(out, cv2.COLOR_GRAY2RGB))
    for u, v in result.detection.corners:
        cv2.circle(out, (round(u), round(v)), 4, (0, 255, 0), 1, cv2.LINE_AA)
    H = result.calibration.homography @ result.surface_from_board
    outline = apply_homography(H, result.board.outline_m())
    cv2.polylines(out, [np.round(outline).astype(np.int32)], True, (255, 0, 0), 1, cv2.LINE_AA)
    return out
