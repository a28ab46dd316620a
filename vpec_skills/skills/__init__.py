"""Skills a planner calls: MakeContact, TracePath, GraspSmallObject, on a shared SkillContext.

Each skill blocks with ``run(ctx)`` or is ticked with ``start(ctx)`` / ``tick()`` /
``cancel()``; :mod:`vpec_skills.skills.trees` wraps any skill as a py_trees behaviour.
"""

from vpec_skills.control import ForceParams
from vpec_skills.skills.acquire import AcquireContact, AcquireParams, AcquirePhase
from vpec_skills.skills.compose import ChildStep, ContactWatch, PhaseHandler, handles
from vpec_skills.skills.context import Observation, SkillContext
from vpec_skills.skills.grasp import GraspParams, GraspPhase, GraspSmallObject
from vpec_skills.skills.make_contact import ContactPhase, MakeContact, MakeContactParams
from vpec_skills.skills.probe_jacobian import ProbeJacobian, ProbeParams, ProbePhase
from vpec_skills.skills.result import Outcome, Reason, SkillResult, Status, fail, succeed
from vpec_skills.skills.safety import Safety
from vpec_skills.skills.sequence import Sequence
from vpec_skills.skills.skill import Skill
from vpec_skills.skills.trace_path import TracePath, TracePathParams, TracePhase, square

__all__ = [
    "AcquireContact",
    "AcquireParams",
    "AcquirePhase",
    "ChildStep",
    "ContactPhase",
    "ContactWatch",
    "ForceParams",
    "GraspParams",
    "GraspPhase",
    "GraspSmallObject",
    "MakeContact",
    "MakeContactParams",
    "Observation",
    "Outcome",
    "PhaseHandler",
    "ProbeJacobian",
    "ProbeParams",
    "ProbePhase",
    "Reason",
    "Safety",
    "Sequence",
    "Skill",
    "SkillContext",
    "SkillResult",
    "Status",
    "TracePath",
    "TracePathParams",
    "TracePhase",
    "fail",
    "handles",
    "square",
    "succeed",
]
