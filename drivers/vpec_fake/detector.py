"""The ``fake`` detector: finds the :class:`FakeWorld`'s object while it lies on the table."""

from __future__ import annotations

from vpec_fake.camera import world_of
from vpec_fake.driver import FakeDriver
from vpec_fake.world import FakeWorld, to_px
from vpec_skills.interfaces import ObjectDetector
from vpec_skills.types import Detection, Frame


class FakeDetector(ObjectDetector):
    """Reports the object ("penny") at its true pixel position, confidence 1.

    Args:
        world: the world to look at; or ``driver``, the fake driver's.
    """

    def __init__(self, world: FakeWorld | None = None, *, driver: FakeDriver | None = None) -> None:
        self.world = world_of(world, driver, "detector")

    def detect(self, frame: Frame) -> list[Detection]:
        w = self.world
        if w.object_xy is None or w.object_z > 0.005:
            return []
        return [Detection("penny", to_px(w.object_xy), 1.0)]
