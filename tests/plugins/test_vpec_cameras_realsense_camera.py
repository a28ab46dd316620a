"""The realsense camera: a clear error without pyrealsense2, and unit conversions against a
stand-in pyrealsense2 module (stream set-up, intrinsics, ms -> s timestamps, exposure in us)."""

from __future__ import annotations

import sys
import types
from typing import Any

import numpy as np
import pytest
from vpec_cameras.realsense_camera import RealSenseCamera

from vpec_skills.errors import CameraError, InvalidInputError


def test_without_pyrealsense2(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)
    with pytest.raises(CameraError, match="pyrealsense2"):
        RealSenseCamera().read()


def _fake_rs(log: dict[str, Any], fail_wait: bool = False) -> types.ModuleType:
    rs = types.ModuleType("pyrealsense2")
    rs.stream = types.SimpleNamespace(color="color")  # type: ignore[attr-defined]
    rs.format = types.SimpleNamespace(rgb8="rgb8")  # type: ignore[attr-defined]
    rs.option = types.SimpleNamespace(  # type: ignore[attr-defined]
        enable_auto_exposure="ae", exposure="exp"
    )
    intr = types.SimpleNamespace(fx=610.0, fy=611.0, ppx=321.0, ppy=239.0, width=640,
                                 height=480, coeffs=[0.1, -0.2, 0.0, 0.0, 0.05])

    class Sensor:
        def set_option(self, opt: str, value: float) -> None:
            log.setdefault("options", {})[opt] = value

    class Profile:
        def get_stream(self, s: str) -> Any:
            return types.SimpleNamespace(as_video_stream_profile=lambda: types.SimpleNamespace(
                get_intrinsics=lambda: intr))

        def get_device(self) -> Any:
            return types.SimpleNamespace(first_color_sensor=Sensor)

    class Color:
        def __bool__(self) -> bool:
            return True

        def get_data(self) -> np.ndarray:
            return np.full((480, 640, 3), 7, np.uint8)

        def get_timestamp(self) -> float:
            return 1234.5

    class Pipeline:
        def start(self, cfg: Any) -> Profile:
            log["streams"] = cfg.streams
            return Profile()

        def wait_for_frames(self, timeout_ms: int) -> Any:
            log["timeout_ms"] = timeout_ms
            if fail_wait:
                raise RuntimeError("Frame didn't arrive within 500")
            return types.SimpleNamespace(get_color_frame=Color)

        def stop(self) -> None:
            log["stopped"] = True

    class Config:
        def __init__(self) -> None:
            self.streams: list[tuple[Any, ...]] = []

        def enable_stream(self, *a: Any) -> None:
            self.streams.append(a)

        def enable_device(self, serial: str) -> None:
            log["serial"] = serial

    rs.pipeline = Pipeline  # type: ignore[attr-defined]
    rs.config = Config  # type: ignore[attr-defined]
    return rs


def test_stream_intrinsics_and_timestamps(monkeypatch: pytest.MonkeyPatch) -> None:
    log: dict[str, Any] = {}
    monkeypatch.setitem(sys.modules, "pyrealsense2", _fake_rs(log))
    with RealSenseCamera(serial="123", exposure_s=0.01, timeout_s=0.5) as cam:
        f = cam.read()
    assert log["streams"] == [("color", 640, 480, "rgb8", 30)]
    assert log["serial"] == "123"
    assert log["options"] == {"ae": 0, "exp": pytest.approx(10000.0)}
    assert log["timeout_ms"] == 500 and log["stopped"]
    assert f.timestamp == pytest.approx(1.2345)
    assert f.image.shape == (480, 640, 3) and f.camera == "realsense"
    assert f.intrinsics is not None
    assert f.intrinsics.K[0, 0] == 610.0 and f.intrinsics.K[1, 2] == 239.0
    assert f.intrinsics.dist[4] == pytest.approx(0.05)


def test_no_frame_is_a_camera_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pyrealsense2", _fake_rs({}, fail_wait=True))
    with RealSenseCamera() as cam, pytest.raises(CameraError, match="no RealSense frame"):
        cam.read()


def test_bad_options() -> None:
    with pytest.raises(InvalidInputError):
        RealSenseCamera(width=0)
    with pytest.raises(InvalidInputError):
        RealSenseCamera(exposure_s=-1)
