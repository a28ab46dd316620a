"""Tests of the safety guard (vpec_skills.skills.safety): timeout, force ceiling, stale estimate,
effort limits, the lift's limit from the ceiling and the driver-call watchdog, on the fake world."""

from __future__ import annotations

import dataclasses

import pytest
from vpec_fake import FakeCamera, FakeDriver, FakeEstimator, FakeWorld, make_context

from vpec_skills.skills import MakeContact, Reason, Safety, SkillContext, Status
from vpec_skills.skills.safety import lift_effort_limit
from vpec_skills.types import Frame, PressureImage


def test_timeout_in_frame_time() -> None:
    w, _d, ctx = make_context()
    r = MakeContact(target_force=3.0, safety=Safety(timeout=0.5)).run(ctx)
    assert r.status is Status.FAILED and r.reason is Reason.TIMEOUT
    assert r.duration == pytest.approx(0.5, abs=0.05)
    assert w.stops == 1


def test_effort_limit_fault_fails_with_effort_limit() -> None:
    w, _d, ctx = make_context(lift_max_force=5.0)
    r = MakeContact(target_force=5.0, max_force=9.0).run(ctx)
    assert r.reason is Reason.EFFORT_LIMIT
    assert "lift:effort_limit" in r.message
    assert w.limits["lift"] == 1.0


def test_effort_limit_raised_by_driver() -> None:
    w = FakeWorld(lift_max_force=5.0)
    ctx = SkillContext(FakeDriver(w, raise_on_fault=True), FakeCamera(w), FakeEstimator(w))
    r = MakeContact(target_force=5.0, max_force=9.0).run(ctx)
    assert r.status is Status.FAILED and r.reason is Reason.EFFORT_LIMIT


def test_force_ceiling() -> None:
    w, _d, ctx = make_context(stiffness=30000.0)
    safety = Safety(max_force=4.0, lift_from_force=False)
    r = MakeContact(target_force=3.0, max_force=4.0, safety=safety).run(ctx)
    assert r.reason is Reason.FORCE_LIMIT and w.stops == 1


def test_few_dropped_frames_are_tolerated_but_a_dead_estimator_is_stale() -> None:
    _w, _d, ctx = make_context(drop={5, 6, 40, 41, 42})
    assert MakeContact(target_force=2.0).run(ctx).succeeded
    _w, _d, ctx = make_context(drop=set(range(30, 1000)))
    r = MakeContact(target_force=2.0).run(ctx)
    assert r.reason is Reason.STALE_ESTIMATE and "estimator hiccup" in r.message


def test_frozen_timestamps_are_stale() -> None:
    w, _d, ctx = make_context()
    for _ in range(3):
        ctx.camera.read()
    w.freeze_time = True
    r = MakeContact(target_force=2.0).run(ctx)
    assert r.reason is Reason.STALE_ESTIMATE and "stopped advancing" in r.message


def test_effort_limits_are_tightened_never_loosened() -> None:
    w, _d, ctx = make_context()
    w.limits["lift"], w.limits["arm"] = 0.5, 1.0
    seen = []
    ctx.observers.append(lambda obs, row: seen.append(dict(w.limits)))
    assert MakeContact(target_force=2.0).run(ctx).succeeded
    assert seen[0]["lift"] == pytest.approx(8.0 / w.lift_max_force)
    assert seen[0]["arm"] == 0.8
    assert w.limits["lift"] == 0.5 and w.limits["arm"] == 1.0


class _LowEstimator(FakeEstimator):
    """Reads half the true pressure (the paper's under-estimation failure)."""

    def estimate(self, frame: Frame) -> PressureImage:
        p = super().estimate(frame)
        return dataclasses.replace(p, pressure=p.pressure * 0.5)


def test_lift_effort_limit_follows_the_force_ceiling() -> None:
    w, d, _ctx = make_context()
    assert lift_effort_limit(d, 8.0) == pytest.approx(8.0 / w.lift_max_force)
    assert lift_effort_limit(d, 100.0) == 0.8
    assert lift_effort_limit(object(), 8.0, 0.7) == 0.7  # type: ignore[arg-type]


def test_an_estimate_reading_low_cannot_press_past_the_ceiling() -> None:
    w = FakeWorld()
    d = FakeDriver(w)
    ctx = SkillContext(d, FakeCamera(w), _LowEstimator(w))
    peak = []
    ctx.observers.append(lambda obs, row: peak.append(w.force()))
    r = MakeContact(target_force=5.0, max_force=6.0, timeout=10.0).run(ctx)
    assert r.status is Status.FAILED and r.reason is Reason.EFFORT_LIMIT
    assert max(peak) <= 6.0 + 0.5
    assert w.limits["lift"] == 1.0


def test_lift_from_force_off_keeps_the_given_fraction() -> None:
    w = FakeWorld()
    d = FakeDriver(w)
    ctx = SkillContext(d, FakeCamera(w), _LowEstimator(w))
    safety = Safety(max_force=6.0, timeout=10.0, lift_from_force=False)
    peak = []
    ctx.observers.append(lambda obs, row: peak.append(w.force()))
    r = MakeContact(target_force=5.0, max_force=6.0, timeout=10.0, safety=safety).run(ctx)
    assert r.succeeded
    assert max(peak) > 9.0


CTRL_C_DURING_A_CALL = """
import signal, threading
from vpec_skills.skills.safety import call_with_timeout, wall_wait

main_thread = threading.main_thread().ident
waiting, interrupted = threading.Event(), threading.Event()
done = []

def on_sigint(signum, frame):
    interrupted.set()
    raise KeyboardInterrupt

def wait(thread, returned, timeout):
    waiting.set()
    return wall_wait(thread, returned, timeout)

def command():
    assert waiting.wait(60.0)
    for _ in range(1200):
        signal.pthread_kill(main_thread, signal.SIGINT)
        if interrupted.wait(0.05):
            break
    assert interrupted.is_set()
    done.append("landed")

signal.signal(signal.SIGINT, on_sigint)
try:
    call_with_timeout("move_to(lift)", command, 60.0, wait)
except KeyboardInterrupt:
    print("interrupted", done)
"""


def test_ctrl_c_while_a_command_runs_lets_it_land_before_the_stop() -> None:
    """A KeyboardInterrupt during a watched driver call waits for the call (a command sent
    after the stop that follows would move the robot again). The command lands only once the
    interrupt has been delivered, which comes while the caller waits for it: the order is set
    by events, not by timers. The signal is sent again until its handler has run: one that
    lands just before the caller's wait blocks is only handled when that wait wakes (CPython
    checks for signals between bytecodes and on an interrupted system call), which here would
    be never. It runs in a process of its own, whose main thread nothing else (another test's
    threads or signals) shares."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", CTRL_C_DURING_A_CALL], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "interrupted ['landed']", proc.stdout + proc.stderr


def test_the_watchdog_asks_the_driver_how_to_wait_and_a_lockstep_world_never_times_a_call(
) -> None:
    """With no ``Safety.call_wait``, a skill's watchdog waits as its driver says
    (``RobotDriver.wait_call``). The fake and sim worlds are lock-step: a command slow on a
    loaded machine returns, where the wall-clock wait gives up on it."""
    import threading

    from vpec_skills.errors import DriverError
    from vpec_skills.skills.safety import call_with_timeout, wall_wait

    asked: list[float] = []

    class Counting(FakeDriver):
        def wait_call(self, thread: threading.Thread, returned: threading.Event,
                      timeout: float) -> bool:
            asked.append(timeout)
            return super().wait_call(thread, returned, timeout)

    w = FakeWorld()
    ctx = SkillContext(Counting(w), FakeCamera(w), FakeEstimator(w))
    MakeContact(target_force=2.0).run(ctx)
    assert asked and set(asked) == {Safety().call_timeout}

    go = threading.Event()

    def slow() -> str:
        go.wait(0.05)
        return "landed"

    with pytest.raises(DriverError, match="hung"):
        call_with_timeout("move_to(lift)", slow, 1e-9, wall_wait)
    assert call_with_timeout("move_to(lift)", slow, 1e-9, FakeDriver(w).wait_call) == "landed"

    told: list[str] = []

    def mine(thread: threading.Thread, returned: threading.Event, timeout: float) -> bool:
        told.append("mine")
        return returned.wait()

    asked.clear()
    ctx = SkillContext(Counting(w), FakeCamera(w), FakeEstimator(w))
    MakeContact(target_force=2.0, safety=Safety(call_wait=mine)).run(ctx)
    assert told and not asked
