"""The skill API in one import: lifecycle, results, the shared context and the safety guard.

The API lives in four modules: :mod:`~vpec_skills.skills.result` (``Status``, ``Reason``,
``SkillResult``, ``Outcome``, ``succeed``, ``fail``), :mod:`~vpec_skills.skills.safety`
(``Safety``, lift limits, the driver-call watchdog), :mod:`~vpec_skills.skills.context`
(``SkillContext``, ``Observation``) and :mod:`~vpec_skills.skills.skill` (``Skill``), with the
composition pieces in :mod:`~vpec_skills.skills.compose`. This module re-exports them, so
``from vpec_skills.skills.base import ...`` in users' code and plugins keeps working.
"""

from __future__ import annotations

from vpec_skills.skills.compose import ChildStep, ContactWatch, PhaseHandler
from vpec_skills.skills.context import (
    MOVED_M,
    Observation,
    Observer,
    SkillContext,
    joint_positions,
    travel,
)
from vpec_skills.skills.result import Metric, Outcome, Reason, SkillResult, Status, fail, succeed
from vpec_skills.skills.safety import (
    Safety,
    call_with_timeout,
    lift_effort_limit,
    lift_full_effort,
)
from vpec_skills.skills.skill import Skill

__all__ = [
    "MOVED_M",
    "ChildStep",
    "ContactWatch",
    "Metric",
    "Observation",
    "Observer",
    "Outcome",
    "PhaseHandler",
    "Reason",
    "Safety",
    "Skill",
    "SkillContext",
    "SkillResult",
    "Status",
    "call_with_timeout",
    "fail",
    "joint_positions",
    "lift_effort_limit",
    "lift_full_effort",
    "succeed",
    "travel",
]
