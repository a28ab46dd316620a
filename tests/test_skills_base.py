"""Tests of the skill API and its safety guard (vpec_skills.skills.base), on the fake world."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import pytest
from vpec_fake import FakeCamera, FakeDriver, FakeEstimator, FakeWorld, make_context

from vpec_skills.errors import InvalidInputError
from vpec_skills.skills import MakeContact, Reason, Safety, Skill, SkillContext, Status
from vpec_skills.skills.base import lift_effort_limit
from vpec_skills.types import Frame, PressureImage


def test_run_succeeds_stops_robot_and_restores_effort_limits() -> None:
    w, d, ctx = make_context()
    w.limits["lift"] = 0.95
    r = MakeContact(target_force=2.0).run(ctx)
    assert r.status is Status.SUCCEEDED and r.reason is Reason.OK and r.succeeded
    assert w.stops >= 1 and d.commands[-1][0] == "stop"
    assert w.limits["lift"] == 0.95
    assert r.trace and r.trace[-1]["phase"] == "regulate" and "gt_force" in r.trace[-1]
    json.dumps(r.to_dict(with_trace=True))


def _status(sk: Skill[Any]) -> Status:
    """``sk.status`` read afresh: mypy keeps an attribute narrowed across method calls."""
    return sk.status


def test_cancel_mid_skill_stops_robot_and_is_idempotent() -> None:
    w, _d, ctx = make_context()
    sk = MakeContact(target_force=3.0)
    sk.cancel()
    assert sk.status is Status.IDLE
    sk.start(ctx)
    for _ in range(10):
        assert sk.tick() is Status.RUNNING
    lift_before = w.lift
    assert w.targets["lift"] < lift_before
    sk.cancel()
    sk.cancel()
    assert _status(sk) is Status.CANCELLED and sk.result is not None
    assert sk.result.reason is Reason.CANCELLED
    assert w.stops == 1
    for _ in range(5):
        ctx.camera.read()
    assert w.lift == pytest.approx(lift_before, abs=1e-3)
    assert sk.tick() is Status.CANCELLED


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


class _InterruptingCamera(FakeCamera):
    def read(self) -> Frame:
        if self.reads == 15:
            raise KeyboardInterrupt
        return super().read()


def test_keyboard_interrupt_stops_robot_and_propagates() -> None:
    w = FakeWorld()
    ctx = SkillContext(FakeDriver(w), _InterruptingCamera(w), FakeEstimator(w))
    sk = MakeContact(target_force=2.0)
    with pytest.raises(KeyboardInterrupt):
        sk.run(ctx)
    assert sk.status is Status.CANCELLED and w.stops == 1
    assert sk.result is not None and sk.result.reason is Reason.INTERRUPTED


class _BrokenDriver(FakeDriver):
    def state(self):  # type: ignore[no-untyped-def]
        if self.world.step_count > 10:
            raise RuntimeError("bus error")
        return super().state()


def test_unexpected_exception_fails_and_stops() -> None:
    w = FakeWorld()
    ctx = SkillContext(_BrokenDriver(w), FakeCamera(w), FakeEstimator(w))
    r = MakeContact(target_force=2.0).run(ctx)
    assert r.status is Status.FAILED and r.reason is Reason.INTERNAL_ERROR
    assert "bus error" in r.message and w.stops == 1


def test_bad_parameters() -> None:
    with pytest.raises(InvalidInputError, match="no parameter"):
        MakeContact(target_forse=2.0)
    with pytest.raises(InvalidInputError, match="max_force"):
        MakeContact(target_force=7.9, max_force=8.0)
    with pytest.raises(InvalidInputError, match="controller"):
        MakeContact(force_params={"controller": "fuzzy"})
    with pytest.raises(InvalidInputError):
        Safety(effort_limits={"lift": 1.5})


def test_start_twice_is_refused() -> None:
    _w, _d, ctx = make_context()
    sk = MakeContact(target_force=2.0)
    sk.start(ctx)
    with pytest.raises(InvalidInputError, match="already running"):
        sk.start(ctx)
    sk.cancel()
    assert sk.run(ctx).succeeded


def test_observers_see_annotated_rows() -> None:
    _w, _d, ctx = make_context()
    rows = []
    ctx.observers.append(lambda obs, row: rows.append(row))
    MakeContact(target_force=2.0).run(ctx)
    assert rows and all("phase" in r for r in rows[:-1])
    assert rows[-1]["target_force"] == 2.0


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


def test_cancel_can_say_it_was_an_interrupt() -> None:
    w = FakeWorld()
    ctx = SkillContext(FakeDriver(w), FakeCamera(w), FakeEstimator(w))
    sk = MakeContact(target_force=2.0)
    sk.start(ctx)
    sk.tick()
    sk.cancel(Reason.INTERRUPTED)
    assert sk.result is not None and sk.result.reason is Reason.INTERRUPTED
    assert sk.status is Status.CANCELLED and w.stops == 1


def test_ctrl_c_while_a_command_runs_lets_it_land_before_the_stop() -> None:
    """A KeyboardInterrupt during a watched driver call waits for the call (a command sent
    after the stop that follows would move the robot again). The command lands only once the
    interrupt has been delivered, which comes while the caller waits for it: the order is set
    by events, not by timers."""
    import signal
    import threading

    from vpec_skills.skills.base import call_with_timeout
    from vpec_skills.skills.safety import wall_wait

    main_thread = threading.main_thread().ident
    assert main_thread is not None
    waiting, interrupted = threading.Event(), threading.Event()
    done: list[str] = []

    def on_sigint(signum: int, frame: object) -> None:
        interrupted.set()
        raise KeyboardInterrupt

    def wait(thread: threading.Thread, returned: threading.Event, timeout: float) -> bool:
        waiting.set()
        return wall_wait(thread, returned, timeout)

    def command() -> None:
        assert waiting.wait(60.0)
        signal.pthread_kill(main_thread, signal.SIGINT)
        assert interrupted.wait(60.0)
        done.append("landed")

    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        with pytest.raises(KeyboardInterrupt):
            call_with_timeout("move_to(lift)", command, 60.0, wait)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert done == ["landed"]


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


def test_keyword_parameters_are_coerced_once_in_the_base() -> None:
    from vpec_skills.skills import TracePath

    sk = TracePath(waypoints=[[0, 0], [1, 2]], jacobian=[[1000, 0], [0, 1000]],
                   force_params={"controller": "pi"}, probe={"joints": ["base", "arm"]})
    p = sk.params
    assert p.waypoints == ((0.0, 0.0), (1.0, 2.0)) and isinstance(p.waypoints[1][1], float)
    assert p.jacobian == ((1000.0, 0.0), (0.0, 1000.0))
    assert p.force_params.controller == "pi" and p.probe.joints == ("base", "arm")
    assert TracePath(waypoints=[[0, 0], [1, 0]], jacobian="kinematic").params.jacobian == \
        "kinematic"


def test_an_unknown_nested_parameter_names_its_dataclass() -> None:
    with pytest.raises(InvalidInputError, match=r"ForceParams has no parameter\(s\) \['fuzz'\]"):
        MakeContact(force_params={"fuzz": 1})
