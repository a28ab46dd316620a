"""What a skill run comes to: its status, why it ended, and the :class:`SkillResult`.

Also :class:`Outcome`, what a skill's control step returns to end the run (built with
:func:`succeed` or :func:`fail`).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any


class Status(enum.StrEnum):
    """Where a skill is in its life."""

    IDLE = "IDLE"
    RUNNING = "RUNNING"
    SUCCEEDED = "SUCCEEDED"
    FAILED = "FAILED"
    CANCELLED = "CANCELLED"

    @property
    def done(self) -> bool:
        """True for the three terminal states."""
        return self in (Status.SUCCEEDED, Status.FAILED, Status.CANCELLED)


class Reason(enum.StrEnum):
    """Why a skill ended (``OK`` on success)."""

    OK = "OK"
    NO_OBJECT = "NO_OBJECT"
    NO_CONTACT = "NO_CONTACT"
    CONTACT_LOST = "CONTACT_LOST"
    EFFORT_LIMIT = "EFFORT_LIMIT"
    FORCE_LIMIT = "FORCE_LIMIT"
    TIMEOUT = "TIMEOUT"
    DROPPED = "DROPPED"
    NOT_GRASPED = "NOT_GRASPED"
    STALE_ESTIMATE = "STALE_ESTIMATE"
    UNCONFIRMED = "UNCONFIRMED"
    DRIVER_ERROR = "DRIVER_ERROR"
    CAMERA_ERROR = "CAMERA_ERROR"
    JACOBIAN = "JACOBIAN"
    CANCELLED = "CANCELLED"
    INTERRUPTED = "INTERRUPTED"
    BAD_INPUT = "BAD_INPUT"
    INTERNAL_ERROR = "INTERNAL_ERROR"


Metric = float | int | str | bool | None


@dataclass
class SkillResult:
    """The outcome of one skill run.

    Attributes:
        skill: the skill's name.
        status: SUCCEEDED, FAILED or CANCELLED.
        reason: a :class:`Reason` code.
        message: a sentence for people.
        metrics: numbers the skill measured (errors, times, ground truth where known).
        trace: one telemetry row per frame the skill saw.
        duration: frame time from the first to the last frame (s).
        children: results of sub-skills, in order.
    """

    skill: str
    status: Status
    reason: Reason
    message: str
    metrics: dict[str, Metric] = field(default_factory=dict)
    trace: list[dict[str, Any]] = field(default_factory=list)
    duration: float = 0.0
    children: list[SkillResult] = field(default_factory=list)

    @property
    def succeeded(self) -> bool:
        """True when the skill reached its goal."""
        return self.status is Status.SUCCEEDED

    def to_dict(self, with_trace: bool = False) -> dict[str, Any]:
        """A JSON-ready dict (the trace only on request: it is long)."""
        d: dict[str, Any] = {
            "skill": self.skill,
            "status": str(self.status),
            "reason": str(self.reason),
            "message": self.message,
            "duration": self.duration,
            "metrics": dict(self.metrics),
            "children": [c.to_dict(with_trace=False) for c in self.children],
        }
        if with_trace:
            d["trace"] = self.trace
        return d


@dataclass(frozen=True)
class Outcome:
    """How a skill's control step ends the run: a terminal status, its reason and a message."""

    status: Status
    reason: Reason
    message: str


def succeed(message: str) -> Outcome:
    """What ``_step`` returns when the goal is reached."""
    return Outcome(Status.SUCCEEDED, Reason.OK, message)


def fail(reason: Reason, message: str) -> Outcome:
    """What ``_step`` returns on failure."""
    return Outcome(Status.FAILED, reason, message)
