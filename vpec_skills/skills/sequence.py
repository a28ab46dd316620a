"""Sequence: a skill that is its children one after another, as py_trees' Sequence is.

A sequence writes no state machine: its :meth:`Sequence.order` is a generator that yields each
child in turn. The first child runs from the sequence's first frame; the code after a
``yield`` runs on the frame that child succeeded on (:attr:`Sequence.obs` is that frame), so it
can read the child's result and build the next one from it, which then runs from the next
frame. ``yield None`` waits one frame: the code after it runs on the sequence's next frame.
The sequence succeeds on the frame its order runs out, and fails with the first child that
fails, on that child's status, reason and message.

A sequence is :attr:`~vpec_skills.skills.skill.Skill.inline`: it moves the robot only through
its children, each of which sets its effort limits and stops the robot on its way out, and its
children's results stand in its place in its parent's result.
"""

from __future__ import annotations

import abc
from collections.abc import Iterator
from typing import Any

from vpec_skills.skills.context import Observation
from vpec_skills.skills.result import Outcome, succeed
from vpec_skills.skills.skill import P, Skill


class Sequence(Skill[P]):
    """Run the children :meth:`order` yields, one after another, on the same frames.

    Example (inside a parent's step, or on its own with ``run(ctx)``)::

        class TouchThenProbe(Sequence[MyParams]):
            def order(self):
                touch = MakeContact(target_force=self.params.force)
                yield touch
                yield ProbeJacobian(force=self.params.force)
    """

    inline = True

    @abc.abstractmethod
    def order(self) -> Iterator[Skill[Any] | None]:
        """Yield each child in turn (None to wait a frame); :attr:`obs` is the latest frame."""

    @property
    def current(self) -> Skill[Any] | None:
        """The child running now (None before the first and after the last)."""
        return self._current

    def _begin(self) -> None:
        assert self.ctx is not None
        self.obs: Observation | None = self.ctx.last
        self._order = self.order()
        self._current: Skill[Any] | None = None
        self._done = False
        self._next()

    def _next(self) -> None:
        """Resume the order: start the child it yields, wait, or note that it has run out."""
        try:
            child = next(self._order)
        except StopIteration:
            self._current, self._done = None, True
            return
        self._current = None if child is None else self.start_child(child)

    def _step(self, obs: Observation) -> Outcome | None:
        self.obs = obs
        if self._current is not None:
            step = self.run_child(self._current, obs)
            if not step.succeeded:
                return step.outcome
        if not self._done:
            self._next()
        return succeed(f"{len(self.children)} step(s) done") if self._done else None
