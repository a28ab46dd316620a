"""A whole ``fake`` rig in one call: world, driver and a ready :class:`SkillContext`, on the
exact estimator or the ``imperfect`` one."""

from __future__ import annotations

from typing import Any

from vpec_fake.camera import FakeCamera
from vpec_fake.detector import FakeDetector
from vpec_fake.driver import FakeDriver
from vpec_fake.estimator import FakeEstimator
from vpec_fake.imperfect import ImperfectEstimator
from vpec_fake.world import FakeWorld
from vpec_skills.compliance import Compliance
from vpec_skills.skills.context import SkillContext


def make_context(
    world: FakeWorld | None = None,
    drop: set[int] | None = None,
    detector: bool = True,
    **world_options: Any,
) -> tuple[FakeWorld, FakeDriver, SkillContext]:
    """A world, its driver and a :class:`SkillContext` over them.

    Args:
        world: the world to use; a new ``FakeWorld(**world_options)`` when None.
        drop: estimator calls (1-based) that fail, as dropped frames.
        detector: give the context the fake object detector.
        world_options: :class:`FakeWorld` fields.
    """
    w = world or FakeWorld(**world_options)
    d = FakeDriver(w)
    det = FakeDetector(w) if detector else None
    ctx = SkillContext(d, FakeCamera(w), FakeEstimator(w, drop), det)
    return w, d, ctx


def make_imperfect_context(
    world: FakeWorld | None = None,
    *,
    sense: str = "fused",
    detector: bool = True,
    estimator_options: dict[str, Any] | None = None,
    **world_options: Any,
) -> tuple[FakeWorld, FakeDriver, SkillContext]:
    """A world, its driver and a :class:`SkillContext` on the ``imperfect`` estimator.

    Args:
        world: the world to use; a new ``FakeWorld(**world_options)`` when None.
        sense: the context's force sense. The fused and mechanics senses get the world's
            spring as the compliance calibration (the fake driver states none of its own).
        detector: give the context the fake object detector.
        estimator_options: :class:`~vpec_fake.imperfect.ImperfectEstimator` options.
        world_options: :class:`FakeWorld` fields.
    """
    w = world or FakeWorld(**world_options)
    d = FakeDriver(w)
    det = FakeDetector(w) if detector else None
    est = ImperfectEstimator(driver=d, **(estimator_options or {}))
    spring = None if sense == "vision" else Compliance(stiffness=w.stiffness, unit="fake",
                                                       source="the fake world's stiffness")
    ctx = SkillContext(d, FakeCamera(w), est, det, sense=sense, compliance=spring)
    return w, d, ctx
