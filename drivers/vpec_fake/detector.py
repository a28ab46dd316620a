"""The ``fake`` detector: finds the :class:`FakeWorld`'s object while it lies on the table."""

from __future__ import annotations

from vpec_fake.camera import world_of
from vpec_fake.driver import FakeDriver
from vpec_fake.world import FakeWorld, to_px
from vpec_skills.interfaces import ObjectDetector
from vpec_skills.types import Detection, Frame

OBJECT_RGB = (200, 40, 40)
"""The colour the fake camera draws the object in."""


class FakeDetector(ObjectDetector):
    """Reports the object ("penny") at its true pixel position, confidence 1, in a frame that
    shows it there (the fake camera's red disc, or a bar with its mask); a frame of the empty
    table gives nothing.

    Args:
        world: the world to look at; or ``driver``, the fake driver's.
    """

    def __init__(self, world: FakeWorld | None = None, *, driver: FakeDriver | None = None) -> None:
        self.world = world_of(world, driver, "detector")

    def detect(self, frame: Frame) -> list[Detection]:
        w = self.world
        if w.object_xy is None or w.object_z > 0.005:
            return []
        u, v = to_px(w.object_xy)
        wid, hgt = frame.size
        iu, iv = round(u), round(v)
        if not (0 <= iu < wid and 0 <= iv < hgt) or tuple(frame.image[iv, iu]) != OBJECT_RGB:
            return []
        if w.object_length <= 0:
            return [Detection("penny", (u, v), 1.0)]
        return [Detection("penny", (u, v), 1.0, mask=w.object_mask())]
