"""The ``fake`` estimator: the :class:`FakeWorld`'s exact pressure, or what a frame shows of it.

With a world (or the fake driver) it returns the world's true pressure for each frame. Without
one it reads the pressure the world drew into the frame's green channel
(:attr:`FakeWorld.show_pressure`), so it can be served from another process
(``vpec serve estimator --model fake``) and still see the rig.
"""

from __future__ import annotations

import numpy as np

from vpec_fake.camera import world_of
from vpec_fake.driver import FakeDriver
from vpec_fake.world import PA_PER_LEVEL, FakeWorld
from vpec_skills.errors import InvalidInputError
from vpec_skills.interfaces import PressureEstimator
from vpec_skills.pressure import pixel_area_map
from vpec_skills.types import Frame, PressureImage


class FakeEstimator(PressureEstimator):
    """Exact pressure of the fake rig.

    Args:
        world: the world whose pressure to return; or ``driver``, the fake driver's. With
            neither, the pressure is decoded from the frame image.
        drop: 1-based call numbers that raise instead, as a failing network would.
    """

    def __init__(
        self,
        world: FakeWorld | None = None,
        drop: set[int] | None = None,
        *,
        driver: FakeDriver | None = None,
    ) -> None:
        has_world = world is not None or driver is not None
        self.world = world_of(world, driver, "estimator") if has_world else None
        self.drop = drop or set()
        self.calls = 0
        self._areas: dict[tuple[bytes, int, int], np.ndarray] = {}

    def estimate(self, frame: Frame) -> PressureImage:
        self.calls += 1
        if self.calls in self.drop:
            raise RuntimeError("estimator hiccup")
        if frame.homography is None:
            raise InvalidInputError("the fake estimator needs frames with a homography")
        if self.world is not None:
            return self.world.pressure(frame.timestamp)
        w, h = frame.size
        key = (frame.homography.tobytes(), w, h)
        if key not in self._areas:
            self._areas = {key: pixel_area_map(frame.homography, w, h)}
        return decode_pressure(frame, self._areas[key])


FLOOR_LEVELS = 2
"""Green levels below this read as no pressure, so JPEG ringing over the whole frame does not
add up to a force."""


def decode_pressure(frame: Frame, pixel_area: np.ndarray | None = None) -> PressureImage:
    """The pressure a :attr:`FakeWorld.show_pressure` frame carries in its green channel
    (``pixel_area``: the frame's pixel areas, when already known)."""
    if frame.homography is None:
        raise InvalidInputError("the fake estimator needs frames with a homography")
    w, h = frame.size
    area = pixel_area if pixel_area is not None else pixel_area_map(frame.homography, w, h)
    levels = frame.image[..., 1].astype(np.float64)
    p = np.where(levels >= FLOOR_LEVELS, levels, 0.0) * PA_PER_LEVEL
    return PressureImage(p, frame.homography, area, frame.timestamp, frame.camera)
