"""Building blocks skills compose with: a child's step, a phase's handler, the contact watch.

:class:`ChildStep` is what :meth:`Skill.run_child <vpec_skills.skills.skill.Skill.run_child>`
returns for one step of a child skill; :data:`PhaseHandler` is the type of one entry in a
skill's phase dispatch table, and :func:`handles` marks the method that is one;
:class:`ContactWatch` is the contact-lost timer every skill that moves while pressing keeps.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

from vpec_skills.skills.result import Outcome, SkillResult, Status

if TYPE_CHECKING:
    from vpec_skills.skills.context import Observation

PhaseHandler = Callable[["Observation"], Outcome | None]
"""One phase's control step: None keeps running, an :class:`Outcome` ends the skill."""

F = TypeVar("F", bound=Callable[..., Any])
HANDLES = "__vpec_phase__"
"""The attribute :func:`handles` sets on a method: the phase it is the step of."""


def handles(*phases: str) -> Callable[[F], F]:
    """Mark a skill's method as the control step of ``phases``, members of its ``Phase`` enum.

    The skill's class checks the marks when it is defined: a phase its ``Phase`` lacks, or a
    member without a step, is a ``TypeError`` there, not a failure in the middle of a run.
    """

    def mark(fn: F) -> F:
        setattr(fn, HANDLES, tuple(str(p) for p in phases))
        return fn

    return mark


@dataclass(frozen=True)
class ChildStep:
    """One step of a child skill: running, succeeded or failed, with the child's result.

    Attributes:
        status: the child's status after the step (RUNNING, SUCCEEDED, FAILED or CANCELLED).
        result: the child's result once it has ended, else None.
        outcome: what the parent's step returns to end with the child's failure
            (its status and reason, the message prefixed with the child's name); None while
            the child runs or once it succeeded.
    """

    status: Status
    result: SkillResult | None = None
    outcome: Outcome | None = None

    @property
    def running(self) -> bool:
        """True while the child goes on."""
        return self.status is Status.RUNNING

    @property
    def succeeded(self) -> bool:
        """True once the child reached its goal."""
        return self.status is Status.SUCCEEDED

    @property
    def failed(self) -> bool:
        """True once the child ended without its goal (FAILED or CANCELLED)."""
        return self.status in (Status.FAILED, Status.CANCELLED)


class ContactWatch:
    """The contact-lost timer: contact may vanish for ``lost_after`` s of frame time, no longer.

    A skill that moves while pressing feeds it every frame; a frame in contact resets it.
    """

    def __init__(self, lost_after: float) -> None:
        self.lost_after = lost_after
        self.since: float | None = None

    def lost(self, t: float, in_contact: bool) -> bool:
        """Update with the frame at time ``t``; True once contact has been missing too long."""
        if in_contact:
            self.since = None
            return False
        if self.since is None:
            self.since = t
        return t - self.since > self.lost_after
