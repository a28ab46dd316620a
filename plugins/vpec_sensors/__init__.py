"""Pressure sensors for vpec-skills: ``replay`` (a recorded VPEC sequence) and ``sensel`` (a
Sensel Morph through Sensel's own Python API). The simulated sensor is ``vpec_sim``'s ``sim``."""

from vpec_sensors.replay import ReplaySensor
from vpec_sensors.sensel import SenselSensor

__all__ = ["ReplaySensor", "SenselSensor"]
