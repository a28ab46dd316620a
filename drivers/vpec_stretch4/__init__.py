"""The ``stretch4`` driver: Hello Robot's Stretch 4 through its RobotClient, in SI units."""

from vpec_stretch4.driver import Stretch4Driver

__all__ = ["Stretch4Driver"]
