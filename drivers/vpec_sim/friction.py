"""Stick-slip friction between the fingertips and the surface.

A fingertip is stuck (static friction) until it slides faster than the scene's ``slip_speed``,
then slips (kinetic friction) until it slows below half of it. With stick-slip off every tip
pair gets the mean of the two coefficients (Coulomb friction).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from vpec_sim.scene import Imperfections


@dataclass
class TipFriction:
    """One fingertip's friction state: stuck or sliding, and where it was last physics step."""

    stuck: bool = True
    last_xy: tuple[float, float] = (0.0, 0.0)


def set_pair_friction(
    model: Any, pair_ids: Sequence[int], pair_tips: Sequence[int], tips: Sequence[TipFriction],
    imp: Imperfections,
) -> None:
    """Write each contact pair's sliding friction from its fingertip's state."""
    for pid, tip in zip(pair_ids, pair_tips, strict=True):
        if imp.stick_slip:
            mu = imp.static_friction if tips[tip].stuck else imp.kinetic_friction
        else:
            mu = 0.5 * (imp.static_friction + imp.kinetic_friction)
        model.pair_friction[pid, 0] = mu
        model.pair_friction[pid, 1] = mu


def update_stick_slip(
    tips: Sequence[TipFriction], site_xpos: Any, tip_sites: Sequence[int], dt: float,
    slip_speed: float,
) -> bool:
    """Move each tip between stuck and sliding from its speed since the last physics step;
    True when any tip changed (the pairs' friction must then be rewritten)."""
    changed = False
    inv_dt = 1.0 / dt
    for tf, s in zip(tips, tip_sites, strict=True):
        x, y = float(site_xpos[s, 0]), float(site_xpos[s, 1])
        speed = math.hypot(x - tf.last_xy[0], y - tf.last_xy[1]) * inv_dt
        tf.last_xy = (x, y)
        if tf.stuck and speed > slip_speed:
            tf.stuck, changed = False, True
        elif not tf.stuck and speed < 0.5 * slip_speed:
            tf.stuck, changed = True, True
    return changed
