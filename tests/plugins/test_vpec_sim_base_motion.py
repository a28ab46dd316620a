"""The sim's base motion: carpet slip of each move, true position from odometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from vpec_sim.base_motion import BaseMove, start_move
from vpec_sim.scene import Imperfections


def test_without_slip_the_base_goes_where_odometry_says() -> None:
    bm = start_move(BaseMove(), 0.0, 0.05, 0.0, Imperfections.off(), np.random.default_rng(0))
    assert bm == BaseMove(0.0, (0.0, 0.0), 0.05)
    assert bm.position(0.03, 0.0) == pytest.approx((0.03, 0.0))
    x, y = bm.position(0.03, math.pi / 2)
    assert (x, y) == pytest.approx((0.0, 0.03))


def test_carpet_slip_is_seeded_and_starts_where_the_last_move_left_the_base() -> None:
    imp = Imperfections()
    a = start_move(BaseMove(), 0.0, 0.05, 0.0, imp, np.random.default_rng(3))
    b = start_move(BaseMove(), 0.0, 0.05, 0.0, imp, np.random.default_rng(3))
    assert a == b and a.scale != 0.0
    end = a.position(0.05, 0.0)
    assert end[0] == pytest.approx(0.05 * (1 + a.scale) + a.noise) and end[1] == a.lateral
    nxt = start_move(a, 0.05, 0.0, 0.0, imp, np.random.default_rng(4))
    assert nxt.start_xy == end and nxt.start_odom == 0.05


def test_a_move_too_short_to_slip_draws_nothing() -> None:
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    bm = start_move(BaseMove(), 0.01, 0.01 + 1e-7, 0.0, Imperfections(), rng)
    assert bm.scale == bm.noise == bm.lateral == 0.0
    assert rng.bit_generator.state == state
