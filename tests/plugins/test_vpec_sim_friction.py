"""The sim's stick-slip fingertip friction."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from vpec_sim.friction import TipFriction, set_pair_friction, update_stick_slip
from vpec_sim.scene import Imperfections


def test_a_tip_slips_above_the_slip_speed_and_sticks_below_half_of_it() -> None:
    tips = [TipFriction(True, (0.0, 0.0))]
    xpos = np.zeros((1, 3))
    dt = 0.01
    xpos[0, 0] = 0.003 * dt
    assert not update_stick_slip(tips, xpos, [0], dt, 0.004) and tips[0].stuck
    xpos[0, 0] += 0.005 * dt
    assert update_stick_slip(tips, xpos, [0], dt, 0.004) and not tips[0].stuck
    xpos[0, 0] += 0.003 * dt
    assert not update_stick_slip(tips, xpos, [0], dt, 0.004) and not tips[0].stuck
    xpos[0, 0] += 0.001 * dt
    assert update_stick_slip(tips, xpos, [0], dt, 0.004) and tips[0].stuck


def test_pair_friction_follows_each_tip() -> None:
    model = SimpleNamespace(pair_friction=np.zeros((2, 5)))
    imp = Imperfections()
    tips = [TipFriction(True), TipFriction(False)]
    set_pair_friction(model, [0, 1], [0, 1], tips, imp)
    assert model.pair_friction[0, 0] == imp.static_friction
    assert model.pair_friction[1, 1] == imp.kinetic_friction
    set_pair_friction(model, [0, 1], [0, 1], tips, Imperfections.off())
    mean = 0.5 * (imp.static_friction + imp.kinetic_friction)
    assert (model.pair_friction[:, :2] == mean).all()
