"""Tests of the composition contract (vpec_skills.skills.compose and Skill's phases/children)."""

from __future__ import annotations

import enum
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from vpec_fake import FakeWorld, make_context

from vpec_skills.errors import InvalidInputError
from vpec_skills.skills import (
    ChildStep,
    ContactWatch,
    MakeContact,
    Outcome,
    PhaseHandler,
    Reason,
    Skill,
    Status,
    fail,
    handles,
    succeed,
)
from vpec_skills.skills.context import Observation

DOC = Path(__file__).parents[1] / "docs" / "skills.md"


def test_contact_watch_trips_only_after_the_grace_time() -> None:
    w = ContactWatch(0.5)
    assert not w.lost(0.0, True)
    assert not w.lost(1.0, False) and w.since == 1.0
    assert not w.lost(1.5, False)
    assert w.lost(1.51, False)
    assert not w.lost(1.6, True) and w.since is None
    assert not w.lost(2.0, False)


def test_child_step_states() -> None:
    assert ChildStep(Status.RUNNING).running
    assert ChildStep(Status.SUCCEEDED).succeeded
    assert ChildStep(Status.FAILED).failed and ChildStep(Status.CANCELLED).failed
    assert not ChildStep(Status.RUNNING).failed and ChildStep(Status.RUNNING).outcome is None


@dataclass(frozen=True)
class _Params:
    target: float = 2.0
    jump_to: str | None = None
    broken_child: bool = False


class _BrokenChild(Skill[_Params]):
    """A child whose start fails (BAD_INPUT)."""

    name = "broken"
    Params = _Params

    def _begin(self) -> None:
        raise InvalidInputError("broken on purpose")

    def _step(self, obs: Observation) -> Outcome | None:
        return None


class _Phase(enum.StrEnum):
    TOUCH = "touch"
    DONE = "done"


class _Parent(Skill[_Params]):
    """Runs a MakeContact child, then succeeds after one more frame; records every ChildStep."""

    name = "parent"
    Params = _Params

    def phase_handlers(self) -> Mapping[str, PhaseHandler]:
        return {_Phase.TOUCH: self._touch, _Phase.DONE: self._done}

    def _begin(self) -> None:
        self.steps: list[ChildStep] = []
        child: Skill[Any] = (_BrokenChild() if self.params.broken_child
                             else MakeContact(target_force=self.params.target, max_descent=0.05))
        self.child = self.start_child(child)
        self.enter(_Phase.TOUCH)

    def _step(self, obs: Observation) -> Outcome | None:
        if self.params.jump_to is not None:
            self.enter(self.params.jump_to)
        return self.step_phase(obs)

    def _touch(self, obs: Observation) -> Outcome | None:
        step = self.run_child(self.child, obs)
        self.steps.append(step)
        if not step.succeeded:
            return step.outcome
        self.enter(_Phase.DONE)
        return None

    def _done(self, obs: Observation) -> Outcome | None:
        return succeed(f"done after {self.phase_time:.3f} s in phase done")


def test_run_child_reports_running_then_succeeded_with_the_result() -> None:
    _w, _d, ctx = make_context(FakeWorld(object_xy=None))
    sk = _Parent()
    r = sk.run(ctx)
    assert r.status is Status.SUCCEEDED, r.message
    assert all(s.running and s.result is None for s in sk.steps[:-1])
    last = sk.steps[-1]
    assert last.succeeded and last.outcome is None
    assert last.result is sk.child.result and last.result is r.children[0]
    assert r.message == "done after 0.033 s in phase done"  # one frame after enter()
    assert [row["phase"] for row in r.trace][-3:] == ["touch", "done", "done"]


def test_a_failing_child_fails_the_parent_with_its_status_and_reason() -> None:
    w, _d, ctx = make_context(FakeWorld(object_xy=None, tip_length=0.0))
    sk = _Parent()
    r = sk.run(ctx)
    assert r.status is Status.FAILED and r.reason is Reason.NO_CONTACT
    assert r.message.startswith("make_contact: no contact after lowering")
    last = sk.steps[-1]
    assert last.failed and last.outcome == Outcome(Status.FAILED, Reason.NO_CONTACT, r.message)
    assert w.stops >= 1


def test_a_child_that_fails_at_start_fails_the_parent_on_its_first_frame() -> None:
    _w, _d, ctx = make_context(FakeWorld(object_xy=None))
    sk = _Parent(broken_child=True)
    r = sk.run(ctx)
    assert r.reason is Reason.BAD_INPUT and r.message == "broken: broken on purpose"
    assert len(sk.steps) == 1 and len(r.trace) == 1


def test_cancelling_the_parent_cancels_the_running_child() -> None:
    w, _d, ctx = make_context(FakeWorld(object_xy=None))
    sk = _Parent()
    sk.start(ctx)
    for _ in range(5):
        sk.tick()
    sk.cancel()
    assert sk.status is Status.CANCELLED and sk.child.status is Status.CANCELLED
    assert w.stops >= 1


def test_a_phase_without_a_handler_is_an_internal_error_and_stops_the_robot() -> None:
    w, _d, ctx = make_context(FakeWorld(object_xy=None))
    r = _Parent(jump_to="nowhere").run(ctx)
    assert r.reason is Reason.INTERNAL_ERROR and "no handler for phase 'nowhere'" in r.message
    assert w.stops >= 1


def test_a_step_for_a_phase_the_enum_lacks_is_an_error_when_the_class_is_defined() -> None:
    with pytest.raises(TypeError, match=r"step for \['nowhere'\], not phases of _Phase"):

        class _Bad(Skill[_Params]):
            Params = _Params
            Phase = _Phase

            @handles(_Phase.TOUCH, _Phase.DONE)
            def _a(self, obs: Observation) -> Outcome | None:
                return None

            @handles("nowhere")
            def _b(self, obs: Observation) -> Outcome | None:
                return None

            def _begin(self) -> None:
                pass


def test_a_phase_without_a_step_is_an_error_when_the_class_is_defined() -> None:
    with pytest.raises(TypeError, match=r"no step for phase\(s\) \['done'\]"):

        class _Bad(Skill[_Params]):
            Params = _Params
            Phase = _Phase

            @handles(_Phase.TOUCH)
            def _a(self, obs: Observation) -> Outcome | None:
                return None

            def _begin(self) -> None:
                pass


class _Marked(Skill[_Params]):
    """Phases by marks: the default _step runs them; ``jump_to`` enters a phase it lacks."""

    name = "marked"
    Params = _Params
    Phase = _Phase

    def _begin(self) -> None:
        self.enter(_Phase.TOUCH)

    @handles(_Phase.TOUCH)
    def _touch(self, obs: Observation) -> Outcome | None:
        self.enter(self.params.jump_to or _Phase.DONE)
        return None

    @handles(_Phase.DONE)
    def _done(self, obs: Observation) -> Outcome | None:
        return succeed("done")


def test_marked_steps_make_the_table_and_the_default_step_runs_it() -> None:
    _w, _d, ctx = make_context(FakeWorld(object_xy=None))
    sk = _Marked()
    assert set(sk.phase_handlers()) == {"touch", "done"}
    r = sk.run(ctx)
    assert r.succeeded and [row["phase"] for row in r.trace] == ["done", "done"]


def test_entering_a_phase_the_enum_lacks_is_an_internal_error_and_stops_the_robot() -> None:
    w, _d, ctx = make_context(FakeWorld(object_xy=None))
    r = _Marked(jump_to="nowhere").run(ctx)
    assert r.reason is Reason.INTERNAL_ERROR and "marked has no phase 'nowhere'" in r.message
    assert w.stops >= 1


def test_make_contact_reports_its_phases() -> None:
    _w, _d, ctx = make_context(FakeWorld(object_xy=None))
    r = MakeContact(target_force=2.0).run(ctx)
    assert list(dict.fromkeys(row["phase"] for row in r.trace)) == ["approach", "regulate"]


def test_enter_restarts_the_phase_clock() -> None:
    _w, _d, ctx = make_context(FakeWorld(object_xy=None))
    sk = _Parent()
    sk.start(ctx)
    while sk.phase == "touch" and sk.tick() is Status.RUNNING:
        pass
    assert sk.elapsed > 1.0 and sk.phase_time == 0.0
    sk.cancel()


def test_a_skill_without_phases_has_an_empty_table() -> None:
    assert dict(_BrokenChild().phase_handlers()) == {}
    assert fail(Reason.JACOBIAN, "x") == Outcome(Status.FAILED, Reason.JACOBIAN, "x")


def test_the_docs_example_runs() -> None:
    """The skill in docs/skills.md ("Writing a skill") runs as written, on the fake world."""
    text = DOC.read_text()
    section = text.split("## Writing a skill: phases and children", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S)
    assert code is not None
    _w, _d, ctx = make_context(FakeWorld(object_xy=None))
    env: dict[str, Any] = {"ctx": ctx, "__name__": "docs_example"}
    exec(compile(code.group(1), str(DOC), "exec", dont_inherit=True), env)
    r = env["result"]
    assert r.status is Status.SUCCEEDED, r.message
    assert [c.skill for c in r.children] == ["make_contact"]
    assert [ph for ph in dict.fromkeys(row["phase"] for row in r.trace)] == ["touch", "hold"]
