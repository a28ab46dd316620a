"""The ``fake`` camera: each read advances the :class:`FakeWorld` one frame and shows it."""

from __future__ import annotations

from vpec_fake.driver import FakeDriver
from vpec_fake.world import HOMOGRAPHY, FakeWorld
from vpec_skills.errors import InvalidInputError
from vpec_skills.interfaces import Camera
from vpec_skills.types import Frame


def world_of(world: FakeWorld | None, driver: FakeDriver | None, who: str) -> FakeWorld:
    """The world given directly or through its driver; a clear error without either."""
    if world is not None:
        return world
    if driver is not None and isinstance(getattr(driver, "world", None), FakeWorld):
        return driver.world
    raise InvalidInputError(f"the fake {who} needs the fake driver (driver=) or its world")


class FakeCamera(Camera):
    """Frames of a :class:`FakeWorld`; reading one is the rig's clock (lock-step).

    Args:
        world: the world to show; or
        driver: the ``fake`` driver whose world to show (what ``vpec run`` passes).
    """

    name = "fake"

    def __init__(self, world: FakeWorld | None = None, *, driver: FakeDriver | None = None) -> None:
        self.world = world_of(world, driver, "camera")
        self.reads = 0

    def read(self) -> Frame:
        self.reads += 1
        self.world.step()
        return Frame(self.world.image(), self.world.t, "fake", homography=HOMOGRAPHY)
