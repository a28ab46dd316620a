"""The ``opencv`` camera: a device index, a URL or a video file through cv2.VideoCapture, or a
folder of images replayed in name order (a VPEC sequence folder replays one of its cameras).

Frames are RGB. Timestamps: a video file's own position (CAP_PROP_POS_MSEC), an image folder's
index / fps (a sequence's recorded timesteps), and for a live device or URL the clock at capture
(``time.monotonic`` unless ``clock`` is given). A calibration file from ``vpec calibrate`` attaches
intrinsics and the surface homography to every frame.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from vpec_skills.calibration import attach, load_calibration
from vpec_skills.data.sequence import CameraCalibration, SequenceReader, is_sequence
from vpec_skills.errors import CalibrationError, CameraError, InvalidInputError
from vpec_skills.interfaces import Camera
from vpec_skills.types import Frame, UInt8Array

log = logging.getLogger(__name__)

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
BACKENDS = {"any": cv2.CAP_ANY, "v4l2": cv2.CAP_V4L2, "ffmpeg": cv2.CAP_FFMPEG,
            "gstreamer": cv2.CAP_GSTREAMER, "dshow": cv2.CAP_DSHOW, "msmf": cv2.CAP_MSMF,
            "avfoundation": cv2.CAP_AVFOUNDATION}


def _to_rgb(img: np.ndarray) -> UInt8Array:
    if img.ndim == 2:
        return np.ascontiguousarray(cv2.cvtColor(img, cv2.COLOR_GRAY2RGB))
    if img.shape[2] == 4:
        return np.ascontiguousarray(cv2.cvtColor(img, cv2.COLOR_BGRA2RGB))
    return np.ascontiguousarray(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))


class OpenCVCamera(Camera):
    """A camera, stream, video file or image folder read with OpenCV.

    Args:
        source: device index (0, "0"), URL ("rtsp://...", "http://..."), video file, or folder.
        camera_name: the camera name put on frames (``Frame.camera``).
        width, height: requested resolution. Devices are asked for it (and a warning names
            what they gave instead); files and folders are resized to it.
        fps: requested device frame rate; the frame rate of a folder's timestamps (default 30).
        exposure: manual exposure in the backend's own units (V4L2: 100 us steps;
            DirectShow/MSMF: log2 seconds); turns auto exposure off where the backend allows.
        auto_exposure: turn auto exposure on (True) or off (False) where the backend allows.
        backend: "any", "v4l2", "ffmpeg", "gstreamer", "dshow", "msmf" or "avfoundation".
        calibration: a calibration JSON path or a CameraCalibration to attach to frames.
        loop: restart a video file or folder at its end instead of raising.
        max_failures: consecutive failed reads of a live source before raising CameraError.
        sequence_camera: which camera of a VPEC sequence folder to replay.
        clock: time source (s) for live sources.
    """

    def __init__(
        self,
        source: int | str = 0,
        camera_name: str = "opencv",
        width: int | None = None,
        height: int | None = None,
        fps: float | None = None,
        exposure: float | None = None,
        auto_exposure: bool | None = None,
        backend: str = "any",
        calibration: str | Path | CameraCalibration | None = None,
        loop: bool = False,
        max_failures: int = 10,
        sequence_camera: int = 0,
        clock: Callable[[], float] | None = None,
    ) -> None:
        if backend not in BACKENDS:
            raise InvalidInputError(
                f"unknown OpenCV backend {backend!r}; backends: {', '.join(BACKENDS)}"
            )
        if (width is None) != (height is None):
            raise InvalidInputError("give both width and height, or neither")
        self.source = source
        self.name = camera_name
        self.width, self.height = width, height
        self.fps = fps
        self.exposure, self.auto_exposure = exposure, auto_exposure
        self.backend = backend
        self.loop = loop
        self.max_failures = int(max_failures)
        self.sequence_camera = int(sequence_camera)
        self.clock = clock or time.monotonic
        self.calibration: CameraCalibration | None = (
            load_calibration(calibration)
            if isinstance(calibration, (str, Path))
            else calibration
        )
        self.kind = self._kind(source)
        if self.kind in ("file", "folder"):
            self.source = str(Path(str(source)).expanduser())
        self._cap: Any = None
        self._files: list[Path] = []
        self._times: list[float] | None = None
        self._index = 0
        self._frames = 0

    @staticmethod
    def _kind(source: int | str) -> str:
        if isinstance(source, int) or (isinstance(source, str) and source.isdigit()):
            return "device"
        if "://" in str(source):
            return "url"
        p = Path(str(source)).expanduser()
        if p.is_dir():
            return "folder"
        if p.is_file():
            return "file"
        raise CameraError(
            f"camera source {source!r} is neither a device index, a URL, a video file nor a "
            "folder of images (no such path)"
        )

    @property
    def is_live(self) -> bool:
        """Whether the source is a device or stream (timestamps from the clock)."""
        return self.kind in ("device", "url")

    # ---------------------------------------------------------------- lifecycle
    def open(self) -> None:
        if self._cap is not None or self._files:
            return
        self._index = self._frames = 0
        if self.kind == "folder":
            self._open_folder()
            return
        src: int | str = int(self.source) if self.kind == "device" else str(self.source)
        cap = cv2.VideoCapture(src, BACKENDS[self.backend])
        if not cap.isOpened():
            cap.release()
            hint = (
                "is it plugged in and not used by another program? (ls /dev/video*)"
                if self.kind == "device"
                else "check the URL and the network" if self.kind == "url"
                else "is it a video format OpenCV's FFmpeg can read?"
            )
            raise CameraError(f"cannot open camera source {self.source!r}: {hint}")
        self._cap = cap
        if self.is_live:
            self._configure(cap)

    def _configure(self, cap: Any) -> None:
        def setp(prop: int, value: float, what: str) -> None:
            if not cap.set(prop, value):
                log.warning("camera %s: the backend does not support setting %s", self.name, what)

        if self.width is not None and self.height is not None:
            setp(cv2.CAP_PROP_FRAME_WIDTH, self.width, "width")
            setp(cv2.CAP_PROP_FRAME_HEIGHT, self.height, "height")
            got = (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
            if got != (self.width, self.height):
                log.warning("camera %s: asked for %dx%d, the device gives %dx%d", self.name,
                            self.width, self.height, *got)
        if self.fps is not None:
            setp(cv2.CAP_PROP_FPS, float(self.fps), "fps")
        if self.auto_exposure is not None or self.exposure is not None:
            auto = bool(self.auto_exposure) if self.exposure is None else False
            # V4L2 takes 3 = aperture priority (auto), 1 = manual; others take 0.75 / 0.25.
            value = (3 if auto else 1) if self.backend == "v4l2" else (0.75 if auto else 0.25)
            setp(cv2.CAP_PROP_AUTO_EXPOSURE, value, "auto exposure")
        if self.exposure is not None:
            setp(cv2.CAP_PROP_EXPOSURE, float(self.exposure), "exposure")

    def _open_folder(self) -> None:
        root = Path(str(self.source)).expanduser()
        if is_sequence(root):
            seq = SequenceReader(root)
            c = self.sequence_camera
            if not 0 <= c < seq.num_cameras:
                raise CameraError(f"sequence {root} has no camera {c} ({seq.num_cameras} cameras)")
            self._files = [seq.image_path(t, c) for t in range(seq.num_frames)]
            self._times = list(seq.timesteps)
            if self.calibration is None:
                self.calibration = seq.calibration(c)
        else:
            self._files = sorted(p for p in root.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
            self._times = None
        if not self._files:
            raise CameraError(
                f"camera folder {root} holds no images ({', '.join(IMAGE_SUFFIXES)})"
            )

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
        self._cap = None
        self._files = []
        self._times = None

    # ---------------------------------------------------------------- frames
    def read(self) -> Frame:
        self.open()
        if self.kind == "folder":
            img, ts = self._read_folder()
        else:
            img, ts = self._read_capture()
        if self.width is not None and self.height is not None and not self.is_live and (
            img.shape[1], img.shape[0]) != (self.width, self.height):
            img = cv2.resize(img, (self.width, self.height), interpolation=cv2.INTER_AREA)
        self._frames += 1
        frame = Frame(image=_to_rgb(img), timestamp=ts, camera=self.name)
        try:
            return attach(frame, self.calibration)
        except CalibrationError as exc:
            raise CameraError(f"camera {self.name}: {exc}") from exc

    def _read_folder(self) -> tuple[np.ndarray, float]:
        if self._index >= len(self._files):
            if not self.loop:
                raise CameraError(
                    f"camera {self.name}: the image folder ended after {len(self._files)} frames"
                )
            self._index = 0
        i = self._index
        path = self._files[i]
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise CameraError(f"camera {self.name}: cannot read image {path}")
        if img.dtype != np.uint8:
            img = cv2.convertScaleAbs(img, alpha=255.0 / max(1.0, float(img.max())))
        self._index += 1
        lap = self._frames // len(self._files)
        if self._times is not None:
            span = self._times[-1] - self._times[0] + (self._times[1] - self._times[0]
                                                       if len(self._times) > 1 else 1.0)
            return img, self._times[i] + lap * span
        return img, self._frames / float(self.fps or 30.0)

    def _read_capture(self) -> tuple[np.ndarray, float]:
        cap = self._cap
        ok, img = cap.read()
        if not self.is_live:
            if not ok and self.loop and self._frames > 0:
                cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
                self._index += 1
                ok, img = cap.read()
            if not ok or img is None:
                raise CameraError(
                    f"camera {self.name}: the video {self.source} ended after {self._frames} frames"
                )
            fps = float(cap.get(cv2.CAP_PROP_FPS)) or float(self.fps or 30.0)
            pos = int(cap.get(cv2.CAP_PROP_POS_FRAMES))
            ms = float(cap.get(cv2.CAP_PROP_POS_MSEC))
            ts = ms / 1000.0 if ms > 0 or pos <= 1 else (pos - 1) / fps
            n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
            return img, ts + self._index * (n / fps if n > 0 else 0.0)
        failures = 0
        while not ok or img is None:
            failures += 1
            if failures >= self.max_failures:
                raise CameraError(
                    f"camera {self.name} ({self.source!r}) stopped delivering frames: "
                    f"{failures} failed reads in a row after {self._frames} frames (unplugged? "
                    "USB bandwidth?)"
                )
            ok, img = cap.read()
        return img, float(self.clock())
