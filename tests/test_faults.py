"""Fault-injection wrappers against tiny scripted plugins."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vpec_skills.errors import CameraError, DriverError, EffortLimitError, InvalidInputError
from vpec_skills.faults import (
    FaultSpec,
    FaultyCamera,
    FaultyDriver,
    FaultyEstimator,
    parse_faults,
)
from vpec_skills.interfaces import Camera, PressureEstimator, RobotDriver
from vpec_skills.pressure import pixel_area_map
from vpec_skills.types import Frame, Joint, PressureImage, RobotState

H = np.array([[3000.0, 0, 10], [0, 3000.0, 10], [0, 0, 1]])


class Counter(Camera):
    """Frames at 10 Hz whose pixel value is the frame index."""

    def __init__(self) -> None:
        self.k = 0

    def read(self) -> Frame:
        self.k += 1
        return Frame(np.full((4, 4, 3), self.k % 256, np.uint8), self.k / 10.0, homography=H)


class Flat(PressureEstimator):
    """1 kPa everywhere."""

    def estimate(self, frame: Frame) -> PressureImage:
        p = np.full((4, 4), 1000.0)
        return PressureImage(p, H, pixel_area_map(H, 4, 4), frame.timestamp)


class Still(RobotDriver):
    """A driver that records commands; its clock is set by the test."""

    def __init__(self) -> None:
        self.t = 0.0
        self.cmds: list[tuple[str, float]] = []

    def connect(self) -> None: ...
    def state(self) -> RobotState:
        return RobotState(self.t, {"lift": 0.5}, {"lift": 0.0})
    def move_to(self, joint: Joint, value: float) -> None:
        self.cmds.append((joint, value))
    def move_by(self, joint: Joint, delta: float) -> None:
        self.cmds.append((joint, delta))
    def stop(self) -> None: ...
    def joint_limits(self) -> dict[str, tuple[float, float]]:
        return {"lift": (0.0, 1.1)}
    def set_effort_limit(self, joint: Joint, fraction: float) -> None: ...
    def effort_limits(self) -> dict[str, float]:
        return {}
    def wait_until_idle(self, timeout: float) -> bool:
        self.t += timeout
        return True


def test_spec_validation_and_parsing() -> None:
    with pytest.raises(InvalidInputError, match="unknown fault kind"):
        FaultSpec("gremlin", 0.0)
    with pytest.raises(InvalidInputError, match="'kind' and 'start'"):
        parse_faults([{"kind": "nan"}])
    (f,) = parse_faults([{"kind": "bias", "start": 1.0, "duration": 0.5, "factor": 0.5}])
    assert f.params == {"factor": 0.5} and f.active(1.2) and not f.active(1.5)
    assert FaultSpec("nan", 0.0).duration == math.inf


def test_short_drop_skips_frames_long_drop_raises() -> None:
    cam = FaultyCamera(Counter(), [FaultSpec("drop", 0.3, 0.2, {"timeout": 1.0})])
    ts = [cam.read().timestamp for _ in range(4)]
    assert ts == pytest.approx([0.1, 0.2, 0.5, 0.6])
    cam = FaultyCamera(Counter(), [FaultSpec("drop", 0.2, params={"timeout": 0.5})])
    cam.read()
    with pytest.raises(CameraError, match=r"no frame for 0\.50 s"):
        cam.read()


def test_freeze_repeats_image_with_new_timestamps() -> None:
    cam = FaultyCamera(Counter(), [FaultSpec("freeze", 0.25)])
    frames = [cam.read() for _ in range(4)]
    assert [int(f.image[0, 0, 0]) for f in frames] == [1, 2, 2, 2]
    assert [f.timestamp for f in frames] == pytest.approx([0.1, 0.2, 0.3, 0.4])


def test_delay_returns_old_frames() -> None:
    cam = FaultyCamera(Counter(), [FaultSpec("delay", 0.0, params={"delay": 0.3})])
    frames = [cam.read() for _ in range(6)]
    assert frames[-1].timestamp == pytest.approx(0.3)


@pytest.mark.parametrize(
    ("kind", "params", "check"),
    [
        ("nan", {}, lambda p: np.isnan(p).all()),
        ("empty", {}, lambda p: (p == 0).all()),
        ("bias", {"factor": 0.5}, lambda p: np.allclose(p, 500.0)),
        ("spurious", {"uv": (1, 1), "pressure_pa": 9000.0}, lambda p: p[1, 1] == 10_000.0),
    ],
)
def test_estimator_faults(kind: str, params: dict[str, object], check: object) -> None:
    est = FaultyEstimator(Flat(), [FaultSpec(kind, 0.15, params=params)])
    cam = Counter()
    before = est.estimate(cam.read())
    assert np.allclose(before.pressure, 1000.0)
    after = est.estimate(cam.read())
    assert check(after.pressure)  # type: ignore[operator]


def test_driver_faults_raise_typed_errors_and_stop_passes_through() -> None:
    inner = Still()
    drv = FaultyDriver(inner, [FaultSpec("driver_raise", 1.0, 1.0), FaultSpec("effort_trip", 3.0)])
    drv.move_by("lift", -0.01)
    inner.t = 1.5
    with pytest.raises(DriverError, match="injected"):
        drv.move_by("lift", -0.01)
    drv.stop()
    assert drv.stop_calls == 1 and inner.cmds == [("lift", -0.01)]
    inner.t = 3.5
    assert "lift:effort_limit" in drv.state().faults
    with pytest.raises(EffortLimitError):
        drv.move_to("lift", 0.2)


def test_driver_hang_blocks_on_sim_time_then_errors() -> None:
    inner = Still()
    drv = FaultyDriver(
        inner, [FaultSpec("driver_hang", 0.0, params={"hang_s": 2.0, "mode": "sim"})]
    )
    with pytest.raises(DriverError, match="hung"):
        drv.move_by("arm", 0.01)
    assert inner.t == pytest.approx(2.0)
