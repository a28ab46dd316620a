"""The ``realsense`` camera: the colour stream of an Intel RealSense (the D435i in Stretch's head,
the D405 on the SE3's gripper) through pyrealsense2, with the device's own intrinsics.

Timestamps are the device's frame timestamps (``frame.get_timestamp()``, ms -> s). pyrealsense2 is
imported in :meth:`RealSenseCamera.open`; without it the camera raises a clear CameraError.
"""

from __future__ import annotations

import contextlib
import importlib
from pathlib import Path
from typing import Any

import numpy as np

from vpec_skills.calibration import attach, load_calibration
from vpec_skills.data.sequence import CameraCalibration
from vpec_skills.errors import CalibrationError, CameraError, InvalidInputError
from vpec_skills.interfaces import Camera
from vpec_skills.types import CameraIntrinsics, Frame


class RealSenseCamera(Camera):
    """An Intel RealSense colour stream.

    Args:
        width, height, fps: the colour stream's mode (must be one the device offers).
        serial: the device's serial number, when several are connected.
        camera_name: the camera name put on frames (``Frame.camera``).
        exposure_s: manual exposure in seconds (auto exposure off); None keeps auto exposure.
        calibration: a calibration JSON path or CameraCalibration (homography, and intrinsics
            unless ``device_intrinsics``).
        device_intrinsics: put the device's factory intrinsics on frames.
        timeout_s: how long :meth:`read` waits for a frame before raising CameraError.
    """

    def __init__(
        self,
        width: int = 640,
        height: int = 480,
        fps: int = 30,
        serial: str | None = None,
        camera_name: str = "realsense",
        exposure_s: float | None = None,
        calibration: str | Path | CameraCalibration | None = None,
        device_intrinsics: bool = True,
        timeout_s: float = 1.0,
    ) -> None:
        if width <= 0 or height <= 0 or fps <= 0:
            raise InvalidInputError(f"bad RealSense mode {width}x{height} @ {fps} fps")
        if exposure_s is not None and exposure_s <= 0:
            raise InvalidInputError(f"exposure must be positive seconds, got {exposure_s}")
        self.width, self.height, self.fps = int(width), int(height), int(fps)
        self.serial = serial
        self.name = camera_name
        self.exposure_s = exposure_s
        self.calibration: CameraCalibration | None = (
            load_calibration(calibration) if isinstance(calibration, (str, Path)) else calibration
        )
        self.device_intrinsics = device_intrinsics
        self.timeout_s = float(timeout_s)
        self.intrinsics: CameraIntrinsics | None = None
        self._rs: Any = None
        self._pipe: Any = None
        self._frames = 0

    def open(self) -> None:
        if self._pipe is not None:
            return
        try:
            rs = importlib.import_module("pyrealsense2")
        except ImportError as exc:
            raise CameraError(
                "the realsense camera needs pyrealsense2, which is not installed: "
                "pip install 'vpec-skills[realsense]' (or pyrealsense2)"
            ) from exc
        self._rs = rs
        pipe = rs.pipeline()
        cfg = rs.config()
        if self.serial:
            cfg.enable_device(str(self.serial))
        cfg.enable_stream(rs.stream.color, self.width, self.height, rs.format.rgb8, self.fps)
        try:
            profile = pipe.start(cfg)
        except RuntimeError as exc:
            which = f"serial {self.serial}" if self.serial else "any device"
            raise CameraError(
                f"cannot start the RealSense colour stream {self.width}x{self.height} @ "
                f"{self.fps} fps on {which}: {exc} (is it connected on USB 3? does it offer "
                "this mode? rs-enumerate-devices lists them)"
            ) from exc
        self._pipe = pipe
        try:
            vsp = profile.get_stream(rs.stream.color).as_video_stream_profile()
            i = vsp.get_intrinsics()
            K = np.array([[i.fx, 0, i.ppx], [0, i.fy, i.ppy], [0, 0, 1.0]])
            self.intrinsics = CameraIntrinsics(
                K=K, dist=np.asarray(list(i.coeffs)[:5], np.float64), width=i.width,
                height=i.height,
            )
            if self.exposure_s is not None:
                sensor = profile.get_device().first_color_sensor()
                sensor.set_option(rs.option.enable_auto_exposure, 0)
                sensor.set_option(rs.option.exposure, float(self.exposure_s) * 1e6)
        except RuntimeError as exc:
            self.close()
            raise CameraError(f"RealSense set-up failed: {exc}") from exc

    def close(self) -> None:
        pipe, self._pipe = self._pipe, None
        if pipe is not None:
            with contextlib.suppress(RuntimeError):
                pipe.stop()

    def read(self) -> Frame:
        self.open()
        try:
            frames = self._pipe.wait_for_frames(int(self.timeout_s * 1000))
        except RuntimeError as exc:
            raise CameraError(
                f"camera {self.name}: no RealSense frame within {self.timeout_s:.1f} s after "
                f"{self._frames} frames ({exc}); unplugged or USB bandwidth exhausted?"
            ) from exc
        color = frames.get_color_frame()
        if not color:
            raise CameraError(f"camera {self.name}: the frame set had no colour frame")
        img = np.ascontiguousarray(np.asanyarray(color.get_data()), dtype=np.uint8)
        self._frames += 1
        frame = Frame(
            image=img,
            timestamp=float(color.get_timestamp()) / 1000.0,
            camera=self.name,
            intrinsics=self.intrinsics,
        )
        try:
            framed = attach(frame, self.calibration)
        except CalibrationError as exc:
            raise CameraError(f"camera {self.name}: {exc}") from exc
        if self.device_intrinsics and self.intrinsics is not None and framed is not frame:
            framed = Frame(framed.image, framed.timestamp, framed.camera, self.intrinsics,
                           framed.homography)
        return framed
