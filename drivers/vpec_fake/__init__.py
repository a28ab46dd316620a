"""vpec_fake: a small scripted rig installed with the core, for testing planners and plugins.

No MuJoCo, no GPU, no display: a gripper above a table, 1 px = 1 mm, stepped one frame per
camera read. Usage::

    from vpec_skills.registry import load_camera, load_driver, load_estimator
    drv = load_driver("fake")                      # FakeWorld options as keywords
    cam = load_camera("fake", driver=drv)
    est = load_estimator("fake", driver=drv)

or :func:`vpec_fake.rig.make_context` for a ready :class:`~vpec_skills.skills.SkillContext`,
or the pytest fixtures in :mod:`vpec_fake.pytest_plugin` (``vpec_fake_context``).
"""

from vpec_fake.camera import FakeCamera
from vpec_fake.detector import FakeDetector
from vpec_fake.driver import FakeDriver
from vpec_fake.estimator import FakeEstimator
from vpec_fake.rig import make_context
from vpec_fake.world import AREA, HOMOGRAPHY, PX_PER_M, FakeWorld, blob_image, to_px

__all__ = [
    "AREA",
    "HOMOGRAPHY",
    "PX_PER_M",
    "FakeCamera",
    "FakeDetector",
    "FakeDriver",
    "FakeEstimator",
    "FakeWorld",
    "blob_image",
    "make_context",
    "to_px",
]
