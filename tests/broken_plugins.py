"""Plugins that each break one rule of their contract, to show the contract catches it
(tests/test_testing_runner.py)."""

from __future__ import annotations

from typing import Any

import numpy as np
from vpec_color.detector import ColorDetector
from vpec_fake.camera import FakeCamera
from vpec_fake.driver import FakeDriver
from vpec_fake.estimator import FakeEstimator

from vpec_skills.interfaces import PressureSensor
from vpec_skills.skills import MakeContact
from vpec_skills.types import Detection, Frame, Joint, PressureImage, SensorFrame


class BlockingDriver(FakeDriver):
    """Breaks "move_to() returns at once": it steps the world until the move is done."""

    def move_to(self, joint: Joint, value: float) -> None:
        super().move_to(joint, value)
        for _ in range(100_000):
            if not self.state().moving:
                break
            self.world.step()


class StopBeforeConnectRaises(FakeDriver):
    """Breaks "stop() never raises before connect()"."""

    connected = False

    def connect(self) -> None:
        self.connected = True

    def stop(self) -> None:
        if not self.connected:
            raise RuntimeError("not connected")
        super().stop()


class BGRCamera(FakeCamera):
    """Breaks "frames are RGB": it hands out OpenCV's channel order."""

    def read(self) -> Frame:
        f = super().read()
        return Frame(np.ascontiguousarray(f.image[..., ::-1]), f.timestamp, f.camera,
                     homography=f.homography)


class KilopascalEstimator(FakeEstimator):
    """Breaks "pressure is in Pa": it reports kPa."""

    def estimate(self, frame: Frame) -> PressureImage:
        p = super().estimate(frame)
        return PressureImage(p.pressure / 1000.0, p.homography, p.pixel_area, p.timestamp,
                             p.camera)


class WorstFirstDetector(ColorDetector):
    """Breaks "the list is best first"."""

    def detect(self, frame: Frame) -> list[Detection]:
        return sorted(super().detect(frame), key=lambda d: d.score)


class BackwardSensor(PressureSensor):
    """Breaks "timestamps never go back": each frame is stamped earlier than the last."""

    def __init__(self) -> None:
        self.t = 10.0

    def read(self) -> SensorFrame:
        self.t -= 0.01
        return SensorFrame(np.zeros((10, 12)), 0.00125, self.t)


class DeafMakeContact(MakeContact):
    """Breaks "cancel() ends a running skill": it ignores cancel()."""

    def cancel(self, *args: Any, **kwargs: Any) -> None:
        return None
