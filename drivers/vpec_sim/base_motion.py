"""The mobile base's motion with carpet slip: where the base truly is, given its odometry.

Each base move draws its own slip (:func:`start_move`): the true distance is
``(1 + scale)`` times the odometry's plus noise, with a sideways drift, both growing along the
move; the odometry never sees it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vpec_sim.scene import Imperfections


@dataclass
class BaseMove:
    """Carpet slip of the current base move: true displacement = (1 + scale) * odometry plus
    noise and sideways drift growing along the move."""

    start_odom: float = 0.0
    start_xy: tuple[float, float] = (0.0, 0.0)
    total: float = 0.0
    scale: float = 0.0
    noise: float = 0.0
    lateral: float = 0.0

    def position(self, motor: float, yaw: float) -> tuple[float, float]:
        """The true (x, y) of the base with its odometry at ``motor`` and heading ``yaw``."""
        odo = motor - self.start_odom
        frac = odo / self.total if abs(self.total) > 1e-9 else 0.0
        along = odo * (1.0 + self.scale) + self.noise * frac
        side = self.lateral * frac
        c, s = math.cos(yaw), math.sin(yaw)
        return (self.start_xy[0] + c * along - s * side, self.start_xy[1] + s * along + c * side)


def start_move(
    current: BaseMove, motor: float, goal: float, yaw: float, imp: Imperfections,
    rng: np.random.Generator,
) -> BaseMove:
    """The slip of a new move from odometry ``motor`` to ``goal``, starting where ``current``
    has truly brought the base (random only with carpet on and a move longer than 1 um)."""
    total = goal - motor
    start = current.position(motor, yaw)
    if imp.carpet and abs(total) > 1e-6:
        # Additive noise and drift grow like a random walk with the move's length
        # (full sigma at 5 cm), so many small steps are not each as noisy as a long move.
        walk = min(1.0, math.sqrt(abs(total) / 0.05))
        return BaseMove(
            motor,
            start,
            total,
            float(rng.normal(0.0, imp.carpet_scale_sigma)),
            float(rng.normal(0.0, imp.carpet_noise_sigma)) * walk,
            float(rng.normal(0.0, imp.carpet_lateral_sigma)) * walk,
        )
    return BaseMove(motor, start, total)
