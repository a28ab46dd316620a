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
    driver_faults,
    parse_faults,
    wrap_faults,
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


# --- the wrappers' new kinds and logs ------------------------------------------------------


def test_base_slip_moves_more_than_odometry_says() -> None:
    inner = Still()
    inner.t = 1.0
    drv = FaultyDriver(inner, [FaultSpec("base_slip", 0.5, 1.0, {"scale": 0.5})])
    drv.move_by("base", 0.02)
    assert inner.cmds[-1][1] == pytest.approx(0.03)
    assert drv.slip == pytest.approx(0.01)
    inner.t = 2.0
    drv.move_by("base", 0.02)
    assert inner.cmds[-1][1] == pytest.approx(0.02)


def test_interrupt_raises_keyboard_interrupt_once_and_logs() -> None:
    cam = FaultyCamera(Counter(), [FaultSpec("interrupt", 0.25)])
    cam.read()
    cam.read()
    with pytest.raises(KeyboardInterrupt):
        cam.read()
    assert cam.interrupted_at == pytest.approx(0.3)
    cam.read()
    assert [row[0] for row in cam.log] == pytest.approx([0.1, 0.2, 0.3, 0.4])


def test_freeze_is_logged_and_the_estimate_freezes_with_the_image() -> None:
    class Stamp(PressureEstimator):
        def estimate(self, frame: Frame) -> PressureImage:
            p = np.full((4, 4), 1000.0 * frame.timestamp)
            return PressureImage(p, H, pixel_area_map(H, 4, 4), frame.timestamp)

    faults = [FaultSpec("freeze", 0.25)]
    cam, est = FaultyCamera(Counter(), faults), FaultyEstimator(Stamp(), faults)
    out = [est.estimate(cam.read()) for _ in range(4)]
    assert [r[2] for r in cam.log] == [False, False, True, True]
    assert [o.pressure[0, 0] for o in out] == pytest.approx([100.0, 200.0, 200.0, 200.0])
    assert [o.timestamp for o in out] == pytest.approx([0.1, 0.2, 0.3, 0.4])


def test_spurious_at_a_surface_point_goes_through_the_homography() -> None:
    est = FaultyEstimator(Flat(), [FaultSpec("spurious", 0.0, params={"xy": (-0.003, -0.003)})])
    p = est.estimate(Counter().read()).pressure
    assert tuple(int(i) for i in np.unravel_index(np.argmax(p), p.shape)) == (1, 1)


def test_blocking_hang_is_released_by_close_and_logged() -> None:
    import threading

    drv = FaultyDriver(Still(), [FaultSpec("driver_hang", 0.0, params={"hang_s": 300.0})])
    errors: list[BaseException] = []

    def call() -> None:
        try:
            drv.move_to("lift", 0.3)
        except BaseException as exc:
            errors.append(exc)

    th = threading.Thread(target=call)
    th.start()
    assert drv.hanging.wait(60.0), "the call never entered the hang"
    assert th.is_alive() and not errors
    assert drv.wait_call(th, threading.Event(), 0.0) is False, "a blocked call counts as hung"
    drv.close()
    th.join(60.0)
    assert not th.is_alive() and isinstance(errors[0], DriverError)
    assert drv.fault_at == 0.0 and drv.closes == 1


def test_wait_call_never_takes_a_slow_call_for_a_hung_one() -> None:
    """The wrapper's watchdog wait decides on the hang, not on time: a call that returns long
    after its limit returns; the wall-clock wait, for contrast, gives up on it."""
    import threading

    from vpec_skills.skills.safety import call_with_timeout, wall_wait

    drv = FaultyDriver(Still(), [])
    go = threading.Event()
    slow = threading.Thread(target=go.wait, daemon=True)
    slow.start()
    assert wall_wait(slow, go, 0.0) is False
    threading.Timer(0.05, go.set).start()
    assert drv.wait_call(slow, go, 0.0) is True
    assert call_with_timeout("move_to(lift)", lambda: drv.move_to("lift", 0.2), 1e-9,
                             drv.wait_call) is None
    assert drv.inner.cmds == [("lift", 0.2)]  # type: ignore[attr-defined]


def test_stop_times_and_flag_times_are_logged() -> None:
    inner = Still()
    drv = FaultyDriver(inner, [FaultSpec("effort_trip", 1.0)])
    inner.t = 0.5
    drv.state()
    drv.stop()
    inner.t = 1.5
    drv.state()
    assert drv.stop_times == [0.5] and drv.flag_seen_at == 1.5 and drv.fault_at == 1.5


def test_wrap_faults_adds_the_drivers_own_faults() -> None:
    inner = Still()
    inner.fault_specs = [{"kind": "driver_raise", "start": 0.0}]  # type: ignore[attr-defined]
    drv, _cam, est = wrap_faults(inner, Counter(), Flat(), [FaultSpec("nan", 5.0)])
    assert [f.kind for f in drv.schedule.faults] == ["driver_raise"]
    assert [f.kind for f in est.schedule.faults] == ["nan"]
    assert driver_faults(object()) == []
    with pytest.raises(DriverError):
        drv.move_to("lift", 0.1)


# --- the skills' guard against the injected faults (fake world, fast) ----------------------


class Ticking(Camera):
    """The fake world's camera with the frame index burnt into a pixel (a live image)."""

    def __init__(self, inner: Camera) -> None:
        self.inner = inner
        self.k = 0

    def read(self) -> Frame:
        f = self.inner.read()
        self.k += 1
        img = f.image.copy()
        img[0, 0] = (self.k % 256, self.k // 256 % 256, 7)
        return Frame(img, f.timestamp, f.camera, f.intrinsics, f.homography)


def _fake_rig(faults: list[FaultSpec], **safety: object) -> tuple[object, FaultyDriver, object]:
    """MakeContact on the fake rig wrapped in ``faults``; its watchdog is told of a hang by the
    wrapper (:meth:`FaultyDriver.wait_call`), so no call is timed."""
    from vpec_fake import make_context

    from vpec_skills.skills import Safety, SkillContext
    from vpec_skills.skills.make_contact import MakeContact

    _w, d, ctx = make_context()
    drv, cam, est = wrap_faults(d, Ticking(ctx.camera), ctx.estimator, faults)
    ctx2 = SkillContext(drv, cam, est)
    guard = Safety(timeout=20.0, call_wait=drv.wait_call, **safety)  # type: ignore[arg-type]
    sk = MakeContact(target_force=3.0, settle_time=5.0, safety=guard)
    return sk, drv, ctx2


def test_guard_stops_a_frozen_camera_on_the_frame_it_becomes_detectable() -> None:
    sk, drv, ctx = _fake_rig([FaultSpec("freeze", 1.0)], max_identical_frames=5)
    r = sk.run(ctx)  # type: ignore[attr-defined]
    assert r.reason == "STALE_ESTIMATE" and "same image" in r.message
    cam = ctx.camera  # type: ignore[attr-defined]
    same = [row for row in cam.log if row[2]]
    assert len(same) == 5 and drv.stop_times[0] == pytest.approx(same[-1][0])


def test_guard_treats_nan_estimates_as_dropped() -> None:
    sk, _drv, ctx = _fake_rig([FaultSpec("nan", 0.5)])
    r = sk.run(ctx)  # type: ignore[attr-defined]
    assert r.status == "FAILED"
    assert ctx.estimator_errors > 0  # type: ignore[attr-defined]
    assert "NaN" in (ctx.last_estimator_error or "")  # type: ignore[attr-defined]
    assert all(row["raw_force"] is None for row in r.trace if row["t"] > 0.5)


def test_guard_does_not_hang_on_a_hung_driver_call() -> None:
    sk, drv, ctx = _fake_rig([FaultSpec("driver_hang", 0.3)])
    try:
        r = sk.run(ctx)  # type: ignore[attr-defined]
    finally:
        drv.close()
    assert r.reason == "DRIVER_ERROR" and "did not return within 1 s" in r.message
    assert drv.stop_times and drv.stop_times[0] == pytest.approx(drv.fault_at)


def test_interrupt_mid_skill_is_reraised_after_a_cancelled_result() -> None:
    sk, drv, ctx = _fake_rig([FaultSpec("interrupt", 0.4)])
    with pytest.raises(KeyboardInterrupt):
        sk.run(ctx)  # type: ignore[attr-defined]
    assert sk.result.status == "CANCELLED"  # type: ignore[attr-defined]
    assert drv.stop_times[0] == pytest.approx(ctx.camera.interrupted_at)  # type: ignore[attr-defined]
