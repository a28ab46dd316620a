"""The opencv camera on a generated video file, an image folder, a VPEC sequence and a scripted
capture device."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from vpec_cameras.opencv_camera import OpenCVCamera

from vpec_skills.data.sequence import CameraCalibration, SequenceWriter
from vpec_skills.errors import CameraError, InvalidInputError
from vpec_skills.registry import load_camera

W, H = 64, 48
BGR = [(255, 0, 0), (0, 255, 0), (0, 0, 255), (255, 255, 0), (0, 255, 255), (255, 0, 255)]


@pytest.fixture
def video(tmp_path: Path) -> Path:
    p = tmp_path / "clip.avi"
    w = cv2.VideoWriter(str(p), cv2.VideoWriter.fourcc(*"MJPG"), 10, (W, H))
    assert w.isOpened()
    for c in BGR:
        w.write(np.full((H, W, 3), c, np.uint8))
    w.release()
    return p


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    d = tmp_path / "imgs"
    d.mkdir()
    for i, c in enumerate(BGR[:3]):
        cv2.imwrite(str(d / f"img_{i:03d}.png"), np.full((H, W, 3), c, np.uint8))
    (d / "notes.txt").write_text("not an image")
    return d


def _cal() -> CameraCalibration:
    K = np.array([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]])
    Hs = np.array([[200.0, 0, 10], [0, 200.0, 5], [0, 0, 1]])
    return CameraCalibration(K=K, homography=Hs, width=W, height=H)


def test_video_file_rgb_and_timestamps(video: Path) -> None:
    with OpenCVCamera(str(video)) as cam:
        assert cam.kind == "file" and not cam.is_live
        frames = [cam.read() for _ in range(len(BGR))]
        with pytest.raises(CameraError, match="ended after 6 frames"):
            cam.read()
    assert [f.timestamp for f in frames] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
    first = frames[0].image
    assert first.shape == (H, W, 3) and first.dtype == np.uint8
    assert first[..., 2].mean() > 200 and first[..., 0].mean() < 50  # BGR blue -> RGB blue
    assert frames[0].homography is None


def test_video_loop_keeps_time_increasing(video: Path) -> None:
    with OpenCVCamera(video.as_posix(), loop=True) as cam:
        ts = [cam.read().timestamp for _ in range(9)]
    assert ts == pytest.approx([0.1 * i for i in range(9)])


def test_file_resize_and_calibration_attached(video: Path, tmp_path: Path) -> None:
    cal_path = tmp_path / "cal.json"
    cal_path.write_text(json.dumps(_cal().to_json()))
    with OpenCVCamera(str(video), width=32, height=24) as cam:
        assert cam.read().size == (32, 24)
    with OpenCVCamera(str(video), calibration=cal_path) as cam:
        f = cam.read()
    assert f.homography is not None and np.allclose(f.homography, _cal().homography)
    assert f.intrinsics is not None and f.intrinsics.K[0, 0] == 50.0
    cam = OpenCVCamera(str(video), width=32, height=24, calibration=_cal())
    with cam, pytest.raises(CameraError, match="recalibrate"):
        cam.read()


def test_image_folder_replay(folder: Path) -> None:
    with OpenCVCamera(str(folder), fps=20) as cam:
        assert cam.kind == "folder"
        frames = [cam.read() for _ in range(3)]
        with pytest.raises(CameraError, match="ended after 3 frames"):
            cam.read()
    assert [f.timestamp for f in frames] == pytest.approx([0.0, 0.05, 0.1])
    assert frames[1].image[0, 0].tolist() == [0, 255, 0]
    assert frames[2].image[0, 0].tolist() == [255, 0, 0]
    with OpenCVCamera(str(folder), loop=True) as cam:
        ts = [cam.read().timestamp for _ in range(5)]
    assert ts == pytest.approx([i / 30 for i in range(5)])


def test_sequence_folder_replays_times_and_calibration(tmp_path: Path) -> None:
    seq = tmp_path / "seq"
    with SequenceWriter(seq, [_cal()], gripper="tendon") as w:
        for i, t in enumerate((10.0, 10.25, 10.5)):
            w.add([np.full((H, W, 3), 40 * i, np.uint8)], np.zeros((105, 185)), t)
    with OpenCVCamera(str(seq)) as cam:
        frames = [cam.read() for _ in range(3)]
    assert [f.timestamp for f in frames] == pytest.approx([10.0, 10.25, 10.5])
    assert frames[0].homography is not None
    with pytest.raises(CameraError, match="no camera 2"):
        OpenCVCamera(str(seq), sequence_camera=2).open()


def test_missing_sources(tmp_path: Path) -> None:
    with pytest.raises(CameraError, match="no such path"):
        OpenCVCamera(str(tmp_path / "nope.mp4"))
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(CameraError, match="holds no images"):
        OpenCVCamera(str(empty)).read()
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"not a video")
    with pytest.raises(CameraError, match="cannot open"):
        OpenCVCamera(str(bad)).open()
    with pytest.raises(InvalidInputError):
        OpenCVCamera(str(bad), backend="nope")
    with pytest.raises(InvalidInputError):
        OpenCVCamera(str(bad), width=10)


class _ScriptedCapture:
    """A cv2.VideoCapture stand-in: delivers ``good`` frames, then fails; records set()."""

    def __init__(self, good: int, opened: bool = True) -> None:
        self.good, self.opened = good, opened
        self.sets: dict[int, float] = {}
        self.released = False

    def __call__(self, src: Any, api: int) -> _ScriptedCapture:
        self.src = src
        return self

    def isOpened(self) -> bool:  # noqa: N802 - OpenCV's name
        return self.opened

    def set(self, prop: int, value: float) -> bool:
        self.sets[prop] = value
        return prop != cv2.CAP_PROP_EXPOSURE

    def get(self, prop: int) -> float:
        return {cv2.CAP_PROP_FRAME_WIDTH: 80.0, cv2.CAP_PROP_FRAME_HEIGHT: 60.0}.get(prop, 0.0)

    def read(self) -> tuple[bool, np.ndarray | None]:
        if self.good <= 0:
            return False, None
        self.good -= 1
        return True, np.zeros((60, 80, 3), np.uint8)

    def release(self) -> None:
        self.released = True


def test_device_options_clock_and_stop_delivering(monkeypatch: pytest.MonkeyPatch) -> None:
    cap = _ScriptedCapture(good=2)
    monkeypatch.setattr(cv2, "VideoCapture", cap)
    t = iter([5.0, 5.1])
    cam = OpenCVCamera(0, width=80, height=60, fps=15, exposure=100, backend="v4l2",
                       max_failures=3, clock=lambda: next(t))
    with cam:
        assert cam.kind == "device" and cap.src == 0
        assert cap.sets[cv2.CAP_PROP_FRAME_WIDTH] == 80 and cap.sets[cv2.CAP_PROP_FPS] == 15
        assert cap.sets[cv2.CAP_PROP_AUTO_EXPOSURE] == 1 and cap.sets[cv2.CAP_PROP_EXPOSURE] == 100
        assert [cam.read().timestamp for _ in range(2)] == [5.0, 5.1]
        with pytest.raises(CameraError, match="stopped delivering frames: 3 failed reads"):
            cam.read()
    assert cap.released


def test_device_not_present(monkeypatch: pytest.MonkeyPatch) -> None:
    cap = _ScriptedCapture(good=0, opened=False)
    monkeypatch.setattr(cv2, "VideoCapture", cap)
    with pytest.raises(CameraError, match="plugged in"):
        OpenCVCamera("3").read()
    assert cap.released


def test_loads_through_registry(video: Path) -> None:
    cam = load_camera("opencv", source=str(video), camera_name="side")
    with cam:
        assert cam.read().camera == "side"
