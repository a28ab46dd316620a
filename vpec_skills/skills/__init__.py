"""Skills a planner calls: MakeContact, TracePath, GraspSmallObject, on a shared SkillContext.

Each skill blocks with ``run(ctx)`` or is ticked with ``start(ctx)`` / ``tick()`` /
``cancel()``; :mod:`vpec_skills.skills.trees` wraps any skill as a py_trees behaviour.
"""

from vpec_skills.skills.base import (
    Observation,
    Reason,
    Safety,
    Skill,
    SkillContext,
    SkillResult,
    Status,
)
from vpec_skills.skills.grasp import GraspParams, GraspSmallObject
from vpec_skills.skills.make_contact import ForceParams, MakeContact, MakeContactParams
from vpec_skills.skills.trace_path import (
    ProbeJacobian,
    ProbeParams,
    TracePath,
    TracePathParams,
    square,
)

__all__ = [
    "ForceParams",
    "GraspParams",
    "GraspSmallObject",
    "MakeContact",
    "MakeContactParams",
    "Observation",
    "ProbeJacobian",
    "ProbeParams",
    "Reason",
    "Safety",
    "Skill",
    "SkillContext",
    "SkillResult",
    "Status",
    "TracePath",
    "TracePathParams",
    "square",
]
