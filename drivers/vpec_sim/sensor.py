"""The ``sim`` pressure sensor: a virtual Sensel Morph (185 x 105 taxels, 1.25 mm pitch, Pa)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from vpec_sim.groundtruth import sensor_pressure
from vpec_sim.scene import SENSOR_PITCH
from vpec_skills.errors import InvalidInputError
from vpec_skills.interfaces import PressureSensor
from vpec_skills.types import SensorFrame

if TYPE_CHECKING:
    from vpec_sim.driver import SimDriver


class SimSensor(PressureSensor):
    """Reads every contact on the virtual sensor (gripper and objects).

    Args:
        driver: the :class:`~vpec_sim.driver.SimDriver` whose scene has a sensor.
        rate: the sensor's own frame rate (Hz), e.g. 100 like a Sensel Morph: ``read()`` then
            returns the newest frame sampled on that clock (at physics-step resolution), which
            lags the world's time by up to 1 / rate. None (default): sample exactly at the
            world's current tick, synchronous with the cameras.
    """

    def __init__(self, driver: SimDriver, rate: float | None = None) -> None:
        world = getattr(driver, "world", None)
        if world is None:
            raise InvalidInputError("SimSensor needs a SimDriver (the sim world)")
        if world.info.sensor_geom is None:
            raise InvalidInputError(
                f"scene {world.scene.name!r} has no sensor; use a *_sensor preset or sensor: true"
            )
        if rate is not None and not (0 < rate <= 1000 and math.isfinite(rate)):
            raise InvalidInputError(f"sensor rate must be in (0, 1000] Hz, got {rate}")
        self.world = world
        self.rate = rate
        self._latest: SensorFrame | None = None
        self._next_k = math.ceil(world.time * rate - 1e-9) if rate else 0
        if rate:
            world.substep_hooks.append(self._sample)

    def _sample(self, t: float) -> None:
        assert self.rate is not None
        if t + 1e-9 >= self._next_k / self.rate:
            self._latest = SensorFrame(sensor_pressure(self.world), SENSOR_PITCH, t)
            self._next_k = math.floor(t * self.rate + 1e-9) + 1

    def read(self) -> SensorFrame:
        if self.rate is None or self._latest is None:
            return SensorFrame(sensor_pressure(self.world), SENSOR_PITCH, self.world.time)
        return self._latest

    def close(self) -> None:
        if self._sample in self.world.substep_hooks:
            self.world.substep_hooks.remove(self._sample)
