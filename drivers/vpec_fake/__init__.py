"""vpec_fake: a small scripted rig installed with the core, for testing planners and plugins.

No MuJoCo, no GPU, no display: a gripper above a table, 1 px = 1 mm, stepped one frame per
camera read. Usage::

    from vpec_skills.registry import load_camera, load_driver, load_estimator
    drv = load_driver("fake")                      # FakeWorld options as keywords
    cam = load_camera("fake", driver=drv)
    est = load_estimator("fake", driver=drv)

or :func:`vpec_fake.rig.make_context` for a ready :class:`~vpec_skills.skills.SkillContext`,
or the pytest fixtures in :mod:`vpec_fake.pytest_plugin` (``vpec_fake_context``).

The names below are imported on first use, so that pytest, which loads the fixtures module in
every run, does not import the skills until a test asks for the rig.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the same names for type checkers; at run time __getattr__ imports them
    from vpec_fake.camera import FakeCamera as FakeCamera
    from vpec_fake.detector import FakeDetector as FakeDetector
    from vpec_fake.driver import FakeDriver as FakeDriver
    from vpec_fake.estimator import FakeEstimator as FakeEstimator
    from vpec_fake.imperfect import ImperfectEstimator as ImperfectEstimator
    from vpec_fake.rig import make_context as make_context
    from vpec_fake.rig import make_imperfect_context as make_imperfect_context
    from vpec_fake.world import AREA as AREA
    from vpec_fake.world import HOMOGRAPHY as HOMOGRAPHY
    from vpec_fake.world import PX_PER_M as PX_PER_M
    from vpec_fake.world import FakeWorld as FakeWorld
    from vpec_fake.world import blob_image as blob_image
    from vpec_fake.world import to_px as to_px

_WHERE = {
    "AREA": "world", "HOMOGRAPHY": "world", "PX_PER_M": "world", "FakeWorld": "world",
    "blob_image": "world", "to_px": "world", "FakeCamera": "camera", "FakeDetector": "detector",
    "FakeDriver": "driver", "FakeEstimator": "estimator", "ImperfectEstimator": "imperfect",
    "make_context": "rig", "make_imperfect_context": "rig",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module 'vpec_fake' has no attribute {name!r}")
    return getattr(importlib.import_module(f"vpec_fake.{_WHERE[name]}"), name)
