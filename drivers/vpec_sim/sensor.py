"""The ``sim`` pressure sensor: a virtual Sensel Morph (185 x 105 taxels, 1.25 mm pitch, Pa)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from vpec_sim.groundtruth import sensor_pressure
from vpec_sim.scene import SENSOR_PITCH
from vpec_skills.errors import InvalidInputError
from vpec_skills.interfaces import PressureSensor
from vpec_skills.types import SensorFrame

if TYPE_CHECKING:
    from vpec_sim.driver import SimDriver


class SimSensor(PressureSensor):
    """Reads every contact on the virtual sensor (gripper and objects) at the world's time.

    Args:
        driver: the :class:`~vpec_sim.driver.SimDriver` whose scene has a sensor.
    """

    def __init__(self, driver: SimDriver) -> None:
        world = getattr(driver, "world", None)
        if world is None:
            raise InvalidInputError("SimSensor needs a SimDriver (the sim world)")
        if world.info.sensor_geom is None:
            raise InvalidInputError(
                f"scene {world.scene.name!r} has no sensor; use a *_sensor preset or sensor: true"
            )
        self.world = world

    def read(self) -> SensorFrame:
        return SensorFrame(sensor_pressure(self.world), SENSOR_PITCH, self.world.time)
