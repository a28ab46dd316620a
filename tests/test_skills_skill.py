"""Tests of the skill lifecycle (vpec_skills.skills.skill): run, start / tick / cancel, the stop
and the limits restored on every way out, parameters, on the fake world."""

from __future__ import annotations

import json
from typing import Any

import pytest
from vpec_fake import FakeCamera, FakeDriver, FakeEstimator, FakeWorld, make_context

from vpec_skills.errors import InvalidInputError
from vpec_skills.skills import MakeContact, Reason, Safety, Skill, SkillContext, Status
from vpec_skills.types import Frame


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


def test_cancel_can_say_it_was_an_interrupt() -> None:
    w = FakeWorld()
    ctx = SkillContext(FakeDriver(w), FakeCamera(w), FakeEstimator(w))
    sk = MakeContact(target_force=2.0)
    sk.start(ctx)
    sk.tick()
    sk.cancel(Reason.INTERRUPTED)
    assert sk.result is not None and sk.result.reason is Reason.INTERRUPTED
    assert sk.status is Status.CANCELLED and w.stops == 1


def test_keyword_parameters_are_coerced_once_in_skill() -> None:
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
