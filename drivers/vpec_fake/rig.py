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
from vpec_skills.fusion import FusionConfig
from vpec_skills.skills.context import SkillContext, make_fusion

FAKE_EFFORT = FusionConfig(effort_lag=0.0, friction_mean=0.0, friction_std=0.0)
"""The fused sense's model of the fake driver's lift effort: the press itself, with no filter
lag and no carriage friction (the defaults model a Stretch's: 80 ms behind, 3.5 N of friction;
on the fake rig they put the contact height 0.8 mm high, 0.3 N, at the 1 cm/s approach)."""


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
            spring as the compliance calibration (the fake driver states none of its own) and
            :data:`FAKE_EFFORT` as the effort's model.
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
    if spring is not None:
        ctx.fusion = make_fusion(d, sense, spring, FAKE_EFFORT)
    return w, d, ctx
