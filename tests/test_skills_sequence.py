"""Tests of vpec_skills.skills.sequence: children one after another, inline in a parent."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from vpec_fake import FakeWorld, make_context

from vpec_skills.skills import MakeContact, Reason, Sequence, Skill, Status


@dataclass(frozen=True)
class _Params:
    first: float = 2.0
    wait: bool = False


class _TwoPresses(Sequence[_Params]):
    """Press at ``first``, then 1 N harder (built from where the first press ended)."""

    name = "two_presses"
    Params = _Params

    def order(self) -> Iterator[Skill[Any] | None]:
        self.frames: list[int] = []
        if self.params.wait:
            yield None
            assert self.obs is not None
            self.frames.append(self.obs.index)
        first = MakeContact(target_force=self.params.first, max_descent=0.05)
        yield first
        assert first.result is not None and self.obs is not None
        self.frames.append(self.obs.index)
        yield MakeContact(target_force=self.params.first + 1.0)


def test_a_sequence_runs_its_children_in_order_and_succeeds_with_the_last() -> None:
    w, _d, ctx = make_context(FakeWorld(object_xy=None))
    sk = _TwoPresses()
    r = sk.run(ctx)
    assert r.status is Status.SUCCEEDED, r.message
    assert [c.skill for c in r.children] == ["make_contact", "make_contact"]
    assert [c.metrics["target_force"] for c in r.children] == [2.0, 3.0]
    assert abs(w.force() - 3.0) <= 0.3
    assert r.duration >= r.children[0].duration + r.children[1].duration


def test_yield_none_waits_one_frame() -> None:
    _w, _d, ctx = make_context(FakeWorld(object_xy=None))
    sk = _TwoPresses(wait=True)
    sk.start(ctx)
    first = ctx.last
    sk.tick()
    assert first is None and sk.frames == [0]  # the code after the wait ran on frame 0
    assert len(sk.children) == 1 and sk.current is sk.children[0]  # it runs from frame 1
    sk.cancel()


def test_a_failing_child_fails_the_sequence_with_its_reason_and_message() -> None:
    w, _d, ctx = make_context(FakeWorld(object_xy=None, tip_length=0.0))
    r = _TwoPresses().run(ctx)
    assert r.status is Status.FAILED and r.reason is Reason.NO_CONTACT
    assert r.message.startswith("make_contact: no contact after lowering")
    assert len(r.children) == 1 and w.stops >= 1


@dataclass(frozen=True)
class _Outer:
    first: float = 2.0


class _Parent(Skill[_Outer]):
    """Runs a _TwoPresses child: the sequence is inline, so its children stand in its place."""

    name = "parent"
    Params = _Outer

    def _begin(self) -> None:
        self.seq = self.start_child(_TwoPresses(first=self.params.first))

    def _step(self, obs: Any) -> Any:
        step = self.run_child(self.seq, obs)
        return step.outcome if not step.succeeded else None if step.running else \
            self._done()

    def _done(self) -> Any:
        from vpec_skills.skills import succeed

        return succeed("both presses done")


def test_an_inline_sequence_sends_no_stop_of_its_own_and_lends_its_children() -> None:
    w, _d, ctx = make_context(FakeWorld(object_xy=None))
    r = _Parent().run(ctx)
    assert r.status is Status.SUCCEEDED, r.message
    assert [c.skill for c in r.children] == ["make_contact", "make_contact"]
    assert w.stops == 3  # each press, then the parent: none from the sequence


def test_an_inline_sequence_fails_its_parent_with_the_childs_own_message() -> None:
    _w, _d, ctx = make_context(FakeWorld(object_xy=None, tip_length=0.0))
    r = _Parent().run(ctx)
    assert r.reason is Reason.NO_CONTACT
    assert r.message.startswith("make_contact: no contact")
