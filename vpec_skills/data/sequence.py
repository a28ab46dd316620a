"""The VPEC sequence format: one folder per recorded sequence, readable by VPEC's own code.

Layout (as VPEC / PressureVision record it)::

    seq/metadata.json            num_cameras, num_frames, timesteps, camera_calibrations{...}
    seq/camera_{c}/{t:05d}.jpg   camera images
    seq/force/{t:05d}.pkl        Sensel raw counts, (105, 185), pickled numpy array
    seq/recording.json           while recording: the metadata without its frames
    seq/frames.jsonl             while recording: one line per complete frame (sizes, CRC-32)

Each calibration carries VPEC's intrinsics keys (fx, fy, cx, cy, k1..k6) and a ``homography``
from sensel coordinates (column, row of the pressure array, as ``cv2.warpPerspective`` uses it)
to image pixels, plus ``"MYCAGE": true`` so VPEC's reader uses that homography. Our own keys
(gripper, pitch, surface-metre homographies, extras) live under ``"vpec_skills"``. The reader
also loads real VPEC recordings that only carry ``ModelViewMatrix`` extrinsics.

Recording is crash-proof: each frame's files are written whole (temporary name, then rename)
before its line goes to ``frames.jsonl``, and the journal is fsynced every second, so a killed
recording reads back up to its last complete frame (:class:`SequenceReader` says ``closed`` is
False) and :func:`repair` turns it into a sequence VPEC's own reader loads. ``metadata.json``
is written by a clean close only, so a folder with it is a finished sequence. Pressure pickles
are read with :func:`vpec_skills.data.safe_pickle.load_array`, which runs no code.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import pickle
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, Self

import cv2
import numpy as np
import numpy.typing as npt

from vpec_skills.data.journal import (
    Journal,
    fsync_path,
    read_journal,
    write_atomic,
    write_json_atomic,
)
from vpec_skills.data.safe_pickle import load_array
from vpec_skills.errors import InvalidInputError
from vpec_skills.types import (
    CameraIntrinsics,
    FloatArray,
    Frame,
    SensorFrame,
    UInt8Array,
    check_gripper,
    check_homography,
)

SENSEL_COUNTS_PER_NEWTON = 1736.0
"""Sensel Morph raw counts per newton (VPEC's ``SENSEL_COUNTS_TO_NEWTON``)."""

SENSEL_PITCH = 0.00125
"""Sensel Morph taxel pitch (m)."""

SENSEL_SHAPE = (105, 185)
"""Sensel Morph taxel grid (rows, cols)."""

FORMAT_VERSION = 1
_OURS = "vpec_skills"
HEADER = "recording.json"
"""An unfinished recording's metadata without its frames (written when recording starts)."""
INDEX = "frames.jsonl"
"""An unfinished recording's frame journal: one line per complete frame."""


def counts_to_kpa(counts: npt.ArrayLike, pitch: float = SENSEL_PITCH) -> FloatArray:
    """Sensel raw counts -> kPa, as VPEC converts them."""
    return np.asarray(counts, dtype=np.float64) / SENSEL_COUNTS_PER_NEWTON / pitch**2 / 1000.0


def kpa_to_counts(kpa: npt.ArrayLike, pitch: float = SENSEL_PITCH) -> FloatArray:
    """kPa -> Sensel raw counts (the inverse of :func:`counts_to_kpa`)."""
    return np.asarray(kpa, dtype=np.float64) * 1000.0 * pitch**2 * SENSEL_COUNTS_PER_NEWTON


def sensel_to_surface(pitch: float = SENSEL_PITCH) -> FloatArray:
    """Homography from sensel (column, row) coordinates to surface metres.

    Taxel (col, row)'s centre sits at ((col + 0.5) pitch, (row + 0.5) pitch), the convention
    of :func:`vpec_skills.pressure.warp_to_image`.
    """
    return np.array([[pitch, 0, 0.5 * pitch], [0, pitch, 0.5 * pitch], [0, 0, 1]], np.float64)


def sensor_corners(
    pitch: float = SENSEL_PITCH, shape: tuple[int, int] = SENSEL_SHAPE
) -> FloatArray:
    """The sensor's corners on the surface (m), in VPEC's order (185,0),(185,105),(0,105),(0,0)."""
    w, h = shape[1] * pitch, shape[0] * pitch
    return np.array([[w, 0.0], [w, h], [0.0, h], [0.0, 0.0]], dtype=np.float64)


def homography_from_pose(K: npt.ArrayLike, R: npt.ArrayLike, t: npt.ArrayLike) -> FloatArray:
    """Surface (z = 0 plane, m) -> image (px) homography of a camera with pose ``R, t``.

    ``R, t`` map surface coordinates into the camera frame (OpenCV convention).
    """
    Km = np.asarray(K, dtype=np.float64)
    Rm = np.asarray(R, dtype=np.float64).reshape(3, 3)
    tv = np.asarray(t, dtype=np.float64).reshape(3)
    H = Km @ np.column_stack([Rm[:, 0], Rm[:, 1], tv])
    return check_homography(H / H[2, 2])


@dataclass(frozen=True)
class CameraCalibration:
    """One camera's calibration in a sequence.

    Attributes:
        K: 3x3 intrinsics.
        homography: surface (m) -> image (px), 3x3.
        width: image width (px).
        height: image height (px).
        dist: OpenCV distortion coefficients.
        rvec: Rodrigues rotation surface -> camera, when the pose is known.
        tvec: translation surface -> camera (m), when the pose is known.
    """

    K: FloatArray
    homography: FloatArray
    width: int
    height: int
    dist: FloatArray = field(default_factory=lambda: np.zeros(5))
    rvec: FloatArray | None = None
    tvec: FloatArray | None = None

    def __post_init__(self) -> None:
        k = np.asarray(self.K, dtype=np.float64)
        if k.shape != (3, 3):
            raise InvalidInputError(f"calibration K must be 3x3, got shape {k.shape}")
        object.__setattr__(self, "K", k)
        object.__setattr__(self, "homography", check_homography(self.homography))
        object.__setattr__(self, "dist", np.asarray(self.dist, dtype=np.float64).ravel())
        for name in ("rvec", "tvec"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, np.asarray(v, dtype=np.float64).reshape(3))
        if self.width <= 0 or self.height <= 0:
            raise InvalidInputError(
                f"calibration image size must be positive, got {self.width} x {self.height}"
            )

    @classmethod
    def from_pose(
        cls,
        K: npt.ArrayLike,
        R: npt.ArrayLike,
        t: npt.ArrayLike,
        width: int,
        height: int,
        dist: npt.ArrayLike | None = None,
    ) -> CameraCalibration:
        """Build a calibration from intrinsics and a surface -> camera pose (R 3x3 or rvec)."""
        Rm = np.asarray(R, dtype=np.float64)
        if Rm.size == 3:
            Rm = np.asarray(cv2.Rodrigues(Rm.reshape(3, 1))[0], dtype=np.float64)
        rvec = np.asarray(cv2.Rodrigues(Rm.reshape(3, 3))[0], dtype=np.float64).ravel()
        return cls(
            K=np.asarray(K, dtype=np.float64),
            homography=homography_from_pose(K, Rm, t),
            width=int(width),
            height=int(height),
            dist=np.zeros(5) if dist is None else np.asarray(dist, dtype=np.float64),
            rvec=rvec,
            tvec=np.asarray(t, dtype=np.float64),
        )

    @property
    def R(self) -> FloatArray | None:  # noqa: N802 - the usual symbol
        """3x3 rotation surface -> camera, when the pose is known."""
        if self.rvec is None:
            return None
        return np.asarray(cv2.Rodrigues(self.rvec.reshape(3, 1))[0], dtype=np.float64)

    @property
    def t(self) -> FloatArray | None:
        """Translation surface -> camera (m), when the pose is known."""
        return self.tvec

    @property
    def intrinsics(self) -> CameraIntrinsics:
        """The intrinsics as the core type."""
        return CameraIntrinsics(K=self.K, dist=self.dist, width=self.width, height=self.height)

    def sensel_homography(self, pitch: float = SENSEL_PITCH) -> FloatArray:
        """Sensel (col, row) -> image homography, the one VPEC warps kPa arrays with."""
        H = self.homography @ sensel_to_surface(pitch)
        return np.asarray(H / H[2, 2], dtype=np.float64)

    def to_json(
        self, pitch: float = SENSEL_PITCH, shape: tuple[int, int] = SENSEL_SHAPE
    ) -> dict[str, Any]:
        """A VPEC-compatible calibration entry, with our exact values alongside."""
        d = np.zeros(8)
        n = min(8, self.dist.size)
        d[:n] = self.dist[:n]
        k1, k2, p1, p2, k3, k4, k5, k6 = (float(x) for x in d)
        imgpts = _apply(self.homography, sensor_corners(pitch, shape))
        out: dict[str, Any] = {
            "fx": float(self.K[0, 0]),
            "fy": float(self.K[1, 1]),
            "cx": float(self.K[0, 2]),
            "cy": float(self.K[1, 2]),
            "k1": k1, "k2": k2, "p1": p1, "p2": p2, "k3": k3, "k4": k4, "k5": k5, "k6": k6,
            "homography": self.sensel_homography(pitch).tolist(),
            "imgpts": imgpts.tolist(),
            "width": int(self.width),
            "height": int(self.height),
            "K": self.K.tolist(),
            "dist": self.dist.tolist(),
            "surface_homography": self.homography.tolist(),
        }
        if self.rvec is not None and self.tvec is not None:
            out["rvec"] = self.rvec.tolist()
            out["tvec"] = self.tvec.tolist()
        return out

    @classmethod
    def from_json(
        cls,
        d: dict[str, Any],
        pitch: float = SENSEL_PITCH,
        width: int | None = None,
        height: int | None = None,
    ) -> CameraCalibration:
        """Parse an entry written by :meth:`to_json` or by VPEC's own recorder."""
        try:
            if "K" in d:
                K = np.asarray(d["K"], dtype=np.float64)
            else:
                K = np.array(
                    [[d["fx"], 0, d["cx"]], [0, d["fy"], d["cy"]], [0, 0, 1]], dtype=np.float64
                )
            if "dist" in d:
                dist = np.asarray(d["dist"], dtype=np.float64)
            else:
                dist = np.array(
                    [d.get(k, 0.0) for k in ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")],
                    dtype=np.float64,
                )
            if "surface_homography" in d:
                H = _matrix3(d["surface_homography"], "surface_homography")
            elif "homography" in d:
                H = _matrix3(d["homography"], "homography") @ np.linalg.inv(
                    sensel_to_surface(pitch)
                )
            elif "ModelViewMatrix" in d:
                H = _vpec_rig_homography(np.asarray(d["ModelViewMatrix"], np.float64), K, pitch)
            else:
                raise InvalidInputError(
                    "calibration has no homography, surface_homography or ModelViewMatrix"
                )
        except KeyError as exc:
            raise InvalidInputError(f"calibration entry lacks key {exc}") from None
        if not np.all(np.isfinite(H)) or abs(H[2, 2]) < 1e-12:
            raise InvalidInputError(
                "calibration homography is not finite or has H[2, 2] = 0, so it cannot be "
                "normalised (a degenerate surface -> image map)"
            )
        w = int(d.get("width", width or 1920))
        h = int(d.get("height", height or 1080))
        rvec = d.get("rvec")
        tvec = d.get("tvec")
        return cls(
            K=K,
            homography=H / H[2, 2],
            width=w,
            height=h,
            dist=dist,
            rvec=None if rvec is None else np.asarray(rvec, dtype=np.float64),
            tvec=None if tvec is None else np.asarray(tvec, dtype=np.float64),
        )


def _matrix3(value: Any, name: str) -> FloatArray:
    m = np.asarray(value, dtype=np.float64)
    if m.shape != (3, 3):
        raise InvalidInputError(f"calibration {name} must be 3 x 3, got shape {m.shape}")
    return m


def _apply(H: FloatArray, pts: FloatArray) -> FloatArray:
    ph = np.hstack([pts, np.ones((len(pts), 1))]) @ H.T
    return np.asarray(ph[:, :2] / ph[:, 2:3], dtype=np.float64)


def _vpec_rig_homography(mvm: FloatArray, K: FloatArray, pitch: float) -> FloatArray:
    """Surface homography of PressureVision's capture rig from its ModelViewMatrix (mm)."""
    rvec = cv2.Rodrigues(mvm[:3, :3])[0]
    tvec = mvm[:3, 3] / 1000.0
    sw, sh, ox, oy, z = 0.235, 0.135, 0.016, 0.014, -0.001
    corners_3d = np.array(
        [[oy + sh, z, ox + sw], [oy, z, ox + sw], [oy, z, ox], [oy + sh, z, ox]], dtype=np.float64
    )
    img, _ = cv2.projectPoints(corners_3d, rvec, tvec, K, np.array([]))
    sensel_2d = np.array([[185, 0], [185, 105], [0, 105], [0, 0]], dtype=np.float64)
    Hs, _ = cv2.findHomography(sensel_2d, img[:, 0, :])
    if Hs is None:
        raise InvalidInputError("could not compute the rig homography from ModelViewMatrix")
    return np.asarray(Hs @ np.linalg.inv(sensel_to_surface(pitch)), dtype=np.float64)


class SequenceWriter:
    """Write one sequence in the VPEC format, each frame durable as it is added.

    Each frame's images and pressure pickle are written whole (temporary name, then rename),
    then one line naming their sizes and CRC-32s is appended to ``frames.jsonl``; the journal
    is fsynced every ``sync_every`` seconds. A recording killed at any moment therefore reads
    back (:class:`SequenceReader`) up to its last complete frame, and a power cut loses at most
    ``sync_every`` seconds. :meth:`close` writes ``metadata.json`` and removes the journal, so a
    folder with ``metadata.json`` is a finished sequence (a capture campaign redoes the others).
    Leaving the ``with`` block on an exception does not close: the recording stays unfinished
    but readable, and :func:`repair` closes it.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        calibrations: Sequence[CameraCalibration],
        gripper: str,
        pitch: float = SENSEL_PITCH,
        shape: tuple[int, int] = SENSEL_SHAPE,
        extra: dict[str, Any] | None = None,
        jpeg_quality: int = 95,
        sync_every: float = 1.0,
    ) -> None:
        if not calibrations:
            raise InvalidInputError("a sequence needs at least one camera calibration")
        self.path = Path(path)
        self.calibrations = list(calibrations)
        self.gripper = check_gripper(gripper)
        self.pitch = float(pitch)
        self.shape = (int(shape[0]), int(shape[1]))
        self.extra = dict(extra or {})
        self.jpeg_quality = int(jpeg_quality)
        self._frames: list[tuple[float, dict[str, Any]]] = []
        self._closed = False
        self.path.mkdir(parents=True, exist_ok=True)
        (self.path / "force").mkdir(exist_ok=True)
        for c in range(len(self.calibrations)):
            (self.path / f"camera_{c}").mkdir(exist_ok=True)
        (self.path / "metadata.json").unlink(missing_ok=True)
        (self.path / INDEX).unlink(missing_ok=True)
        write_json_atomic(self.path / HEADER, self.metadata())
        self._journal = Journal(self.path / INDEX, sync_every=sync_every, default=_jsonable)

    @property
    def num_frames(self) -> int:
        """Frames added so far."""
        return len(self._frames)

    @property
    def timesteps(self) -> list[float]:
        """Each frame's timestamp (a copy)."""
        return [ts for ts, _ in self._frames]

    @property
    def frame_info(self) -> list[dict[str, Any]]:
        """Each frame's ``info`` (a copy of the list)."""
        return [info for _, info in self._frames]

    def _check_frame(
        self, images: Sequence[UInt8Array], pressure_kpa: npt.ArrayLike, timestamp: float
    ) -> tuple[list[np.ndarray], FloatArray]:
        if self._closed:
            raise InvalidInputError(f"sequence {self.path} is already closed")
        if len(images) != len(self.calibrations):
            raise InvalidInputError(
                f"expected {len(self.calibrations)} images (one per camera), got {len(images)}"
            )
        p = np.asarray(pressure_kpa, dtype=np.float64)
        if p.shape != self.shape:
            raise InvalidInputError(f"pressure must have shape {self.shape}, got {p.shape}")
        if not np.isfinite(timestamp):
            raise InvalidInputError(f"timestamp must be finite, got {timestamp}")
        out = []
        for c, (img, cal) in enumerate(zip(images, self.calibrations, strict=True)):
            a = np.asarray(img)
            if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
                raise InvalidInputError(
                    f"camera {c} image must be RGB uint8 (H, W, 3), got {a.dtype} {a.shape}"
                )
            if (a.shape[1], a.shape[0]) != (cal.width, cal.height):
                raise InvalidInputError(
                    f"camera {c} image is {a.shape[1]} x {a.shape[0]}, its calibration says "
                    f"{cal.width} x {cal.height}"
                )
            out.append(a)
        return out, p

    def _encode(self, images: list[np.ndarray], p: FloatArray, t: int) -> list[tuple[str, bytes]]:
        blobs: list[tuple[str, bytes]] = []
        for c, a in enumerate(images):
            ok, buf = cv2.imencode(
                ".jpg", cv2.cvtColor(a, cv2.COLOR_RGB2BGR),
                [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality],
            )
            if not ok:
                raise InvalidInputError(f"could not encode camera {c} image for {self.path}")
            blobs.append((f"camera_{c}/{t:05d}.jpg", buf.tobytes()))
        counts = kpa_to_counts(np.clip(p, 0.0, None), self.pitch).astype(np.float32)
        blobs.append((f"force/{t:05d}.pkl", pickle.dumps(counts, protocol=pickle.HIGHEST_PROTOCOL)))
        return blobs

    def add(
        self,
        images: Sequence[UInt8Array],
        pressure_kpa: npt.ArrayLike,
        timestamp: float,
        info: dict[str, Any] | None = None,
    ) -> int:
        """Add one time step: one RGB uint8 image per camera and the sensor's kPa frame.

        The frame is complete, on disk and in the journal, when this returns. One interrupted
        part-way (a signal's ``KeyboardInterrupt``, an error) is kept, and counted, if its
        index line went in whole, and otherwise leaves no file of it behind.

        Returns:
            The frame index.
        """
        imgs, p = self._check_frame(images, pressure_kpa, timestamp)
        t = len(self._frames)
        blobs = self._encode(imgs, p, t)
        record: dict[str, Any] = {
            "t": t,
            "timestamp": float(timestamp),
            "files": {rel: [len(data), zlib.crc32(data)] for rel, data in blobs},
            "info": dict(info or {}),
        }
        mark = self._journal.size
        try:
            for rel, data in blobs:
                write_atomic(self.path / rel, data)
            self._journal.append(record, [self.path / rel for rel, _ in blobs])
            self._keep(record)
        except BaseException:
            # A signal (KeyboardInterrupt) may land anywhere here, the journal's fsync included:
            # the journal's file says whether the frame went in, not how far this code got.
            if self._journal.settle(mark):
                self._keep(record)
            else:
                for rel, _ in blobs:
                    (self.path / rel).unlink(missing_ok=True)
                    (self.path / (rel + ".tmp")).unlink(missing_ok=True)
            raise
        return t

    def _keep(self, record: dict[str, Any]) -> None:
        """Count a frame whose index line is whole (once: a second call does nothing)."""
        if len(self._frames) == record["t"]:
            self._frames.append((float(record["timestamp"]), record["info"]))

    def metadata(self) -> dict[str, Any]:
        """The metadata document as it will be written."""
        return {
            "num_cameras": len(self.calibrations),
            "num_frames": len(self._frames),
            "timesteps": self.timesteps,
            "camera_calibrations": {
                str(c): cal.to_json(self.pitch, self.shape)
                for c, cal in enumerate(self.calibrations)
            },
            "MYCAGE": True,
            _OURS: {
                "format_version": FORMAT_VERSION,
                "gripper": self.gripper,
                "pitch": self.pitch,
                "shape": list(self.shape),
                "extra": self.extra,
                "frame_info": self.frame_info,
            },
        }

    def flush(self) -> None:
        """Make every frame added so far durable now (fsync), not at the next periodic sync."""
        self._journal.sync()

    def close(self) -> None:
        """Finish the sequence: write metadata.json, remove the journal. Idempotent."""
        if self._closed:
            return
        self._journal.close()
        write_json_atomic(self.path / "metadata.json", self.metadata(), default=_jsonable)
        (self.path / INDEX).unlink(missing_ok=True)
        (self.path / HEADER).unlink(missing_ok=True)
        self._closed = True

    def abandon(self) -> None:
        """Stop writing without finishing: the recording stays readable, unfinished."""
        self._journal.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abandon()


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


def _crc_file(path: Path) -> tuple[int, int] | None:
    try:
        data = path.read_bytes()
    except OSError:
        return None
    return len(data), zlib.crc32(data)


def _recovered(path: Path) -> tuple[dict[str, Any], int]:
    """The metadata of an unfinished recording from its header and journal, and frames dropped.

    A frame counts when its journal line is whole and every file it names has the size and
    CRC-32 recorded; from the first frame that fails, the rest are dropped.
    """
    try:
        with open(path / HEADER, encoding="utf-8") as f:
            meta: dict[str, Any] = json.load(f)
    except (OSError, json.JSONDecodeError) as exc:
        raise InvalidInputError(f"cannot read {path / HEADER}: {exc}") from exc
    records, torn = read_journal(path / INDEX)
    good: list[dict[str, Any]] = []
    for i, rec in enumerate(records):
        try:
            ok = rec["t"] == i and all(
                _crc_file(path / rel) == (int(v[0]), int(v[1])) for rel, v in rec["files"].items()
            )
            float(rec["timestamp"])
        except (KeyError, TypeError, ValueError, IndexError):
            ok = False
        if not ok:
            break
        good.append(rec)
    meta["num_frames"] = len(good)
    meta["timesteps"] = [float(r["timestamp"]) for r in good]
    meta.setdefault(_OURS, {})["frame_info"] = [dict(r.get("info") or {}) for r in good]
    return meta, torn + len(records) - len(good)


class SequenceReader:
    """Read one sequence in the VPEC format (ours, or a real VPEC / PressureVision recording).

    An unfinished recording (killed before it closed) reads up to its last complete frame;
    ``closed`` is then False and ``dropped_frames`` counts what its end lost.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        meta_path = self.path / "metadata.json"
        self.closed = True
        self.dropped_frames = 0
        if meta_path.is_file():
            try:
                with open(meta_path, encoding="utf-8") as f:
                    self.metadata: dict[str, Any] = json.load(f)
            except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
                raise InvalidInputError(f"cannot read {meta_path}: {exc}") from exc
        elif (self.path / HEADER).is_file():
            self.metadata, self.dropped_frames = _recovered(self.path)
            self.closed = False
        else:
            raise InvalidInputError(
                f"{self.path} is not a VPEC sequence: no metadata.json (nor {HEADER} of an "
                "unfinished recording)"
            )
        if not isinstance(self.metadata, dict):
            raise InvalidInputError(f"{meta_path} is not a JSON object")
        try:
            self.num_cameras = int(self.metadata["num_cameras"])
            self.num_frames = int(self.metadata["num_frames"])
            self.timesteps = [float(x) for x in self.metadata["timesteps"]]
            ours = self.metadata.get(_OURS, {})
            self.pitch = float(ours.get("pitch", SENSEL_PITCH))
            self.shape = tuple(int(x) for x in ours.get("shape", SENSEL_SHAPE))
            self.extra: dict[str, Any] = dict(ours.get("extra", {}))
            self.frame_info: list[dict[str, Any]] = list(ours.get("frame_info", []))
            gripper = ours.get("gripper")
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise InvalidInputError(f"{meta_path} lacks VPEC key or value: {exc}") from None
        if len(self.timesteps) < self.num_frames:
            raise InvalidInputError(
                f"{meta_path} says {self.num_frames} frames but has {len(self.timesteps)} timesteps"
            )
        self._gripper: str | None = (str(gripper) if gripper else None) or self._guess_gripper()
        self._cals: dict[int, CameraCalibration] = {}

    def _guess_gripper(self) -> str | None:
        parts = [p.lower() for p in self.path.resolve().parts]
        if any("stretch" in p for p in parts):
            return "tendon"
        if any("soft" in p or "pneumatic" in p for p in parts):
            return "pneumatic"
        return None

    @property
    def gripper(self) -> str | None:
        """"tendon" or "pneumatic", when the sequence says (or its path shows) which."""
        return self._gripper

    def __len__(self) -> int:
        return self.num_frames

    def _check(self, t: int, c: int | None = None) -> None:
        if not 0 <= t < self.num_frames:
            raise InvalidInputError(f"frame {t} out of range 0..{self.num_frames - 1}")
        if c is not None and not 0 <= c < self.num_cameras:
            raise InvalidInputError(f"camera {c} out of range 0..{self.num_cameras - 1}")

    def calibration(self, c: int) -> CameraCalibration:
        """Camera ``c``'s calibration."""
        if not 0 <= c < self.num_cameras:
            raise InvalidInputError(f"camera {c} out of range 0..{self.num_cameras - 1}")
        if c not in self._cals:
            cals = self.metadata.get("camera_calibrations", {})
            entry = cals.get(str(c))
            if entry is None:
                raise InvalidInputError(f"{self.path} has no calibration for camera {c}")
            size = None
            if "width" not in entry:
                img = self.image(0, c) if self.num_frames else None
                size = None if img is None else (img.shape[1], img.shape[0])
            self._cals[c] = CameraCalibration.from_json(
                entry,
                pitch=self.pitch,
                width=None if size is None else size[0],
                height=None if size is None else size[1],
            )
        return self._cals[c]

    def image_path(self, t: int, c: int) -> Path:
        """Where frame ``t`` of camera ``c`` lies."""
        return self.path / f"camera_{c}" / f"{t:05d}.jpg"

    def image(self, t: int, c: int) -> UInt8Array:
        """Frame ``t`` of camera ``c``, RGB uint8."""
        self._check(t, c)
        p = self.image_path(t, c)
        bgr = cv2.imread(str(p), cv2.IMREAD_COLOR)
        if bgr is None:
            raise InvalidInputError(f"cannot read image {p}")
        return np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))

    def pressure_kpa(self, t: int) -> FloatArray:
        """Sensor frame ``t`` in kPa, (105, 185)."""
        self._check(t)
        p = self.path / "force" / f"{t:05d}.pkl"
        counts = load_array(p)
        if counts.shape != tuple(self.shape):
            raise InvalidInputError(
                f"pressure frame {p} has shape {counts.shape}, the sequence says {self.shape}"
            )
        return counts_to_kpa(counts, self.pitch)

    def sensor_frame(self, t: int) -> SensorFrame:
        """Sensor frame ``t`` in Pa, as the core type."""
        return SensorFrame(
            pressure=self.pressure_kpa(t) * 1000.0, pitch=self.pitch, timestamp=self.timesteps[t]
        )

    def frame(self, t: int, c: int) -> Frame:
        """Frame ``t`` of camera ``c`` with its timestamp, intrinsics and surface homography."""
        cal = self.calibration(c)
        return Frame(
            image=self.image(t, c),
            timestamp=self.timesteps[t],
            camera=f"camera_{c}",
            intrinsics=cal.intrinsics,
            homography=cal.homography,
        )


def is_sequence(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a finished sequence folder (it has metadata.json)."""
    return (Path(path) / "metadata.json").is_file()


def find_sequences(root: str | os.PathLike[str]) -> list[Path]:
    """Every finished sequence folder under ``root`` (itself included), sorted."""
    r = Path(root)
    if is_sequence(r):
        return [r]
    return sorted(p.parent for p in r.rglob("metadata.json"))


def is_recording(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` holds a sequence, finished or not (metadata.json or recording.json)."""
    p = Path(path)
    return (p / "metadata.json").is_file() or (p / HEADER).is_file()


def sequence_info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """What a sequence folder holds and whether it was closed cleanly (or repaired)."""
    r = SequenceReader(path)
    ours = r.metadata.get(_OURS, {})
    repaired = ours.get("repaired") if isinstance(ours, dict) else None
    ts = r.timesteps[: r.num_frames]
    return {
        "path": str(r.path),
        "closed": r.closed,
        "repaired": repaired,
        "frames": r.num_frames,
        "dropped_frames": r.dropped_frames,
        "cameras": r.num_cameras,
        "gripper": r.gripper,
        "duration_s": ts[-1] - ts[0] if len(ts) > 1 else 0.0,
    }


def repair(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Turn a killed recording into a finished sequence VPEC's own reader loads.

    Keeps every complete frame (see :class:`SequenceReader`), deletes the files of the frame
    that was being written and any temporary file, writes ``metadata.json`` (noting the repair
    under ``vpec_skills.repaired``) and removes the journal. A finished sequence is left alone.

    Returns:
        :func:`sequence_info` of the result, with ``"changed"``: whether anything was done.
    """
    p = Path(path)
    reader = SequenceReader(p)
    if reader.closed:
        return {**sequence_info(p), "changed": False}
    n = reader.num_frames
    meta = reader.metadata
    meta[_OURS]["repaired"] = {
        "frames_kept": n,
        "frames_dropped": reader.dropped_frames,
        "at": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }
    folders = ["force", *(f"camera_{c}" for c in range(reader.num_cameras))]
    for folder in folders:
        for f in (p / folder).glob("*"):
            stem = f.name.split(".", 1)[0]
            if f.name.endswith(".tmp") or (stem.isdigit() and int(stem) >= n):
                f.unlink(missing_ok=True)
        fsync_path(p / folder)
    write_json_atomic(p / "metadata.json", meta, default=_jsonable)
    (p / INDEX).unlink(missing_ok=True)
    (p / HEADER).unlink(missing_ok=True)
    return {**sequence_info(p), "changed": True}


def describe(info: dict[str, Any]) -> str:
    """One line for people from :func:`sequence_info` (or :func:`repair`)."""
    if info["closed"] and info.get("repaired"):
        state = (f"repaired (closed after a kill; {info['repaired'].get('frames_dropped', 0)} "
                 "incomplete frame(s) dropped)")
    elif info["closed"]:
        state = "closed cleanly"
    else:
        state = (f"NOT closed (killed while recording; {info['dropped_frames']} incomplete "
                 f"frame(s) dropped on reading; `vpec data repair {info['path']}` closes it)")
    return (f"{info['path']}: {info['frames']} frames from {info['cameras']} camera(s) over "
            f"{info['duration_s']:.2f} s, gripper {info['gripper']}; {state}")
