"""Objects: the paper's Table II sizes, user specs, clear errors."""

from __future__ import annotations

import numpy as np
import pytest
from vpec_sim.objects import CATALOGUE, TABLE_II, object_geoms, object_spec

from vpec_skills.errors import InvalidInputError

PAPER_MM = {
    "washer": (10, 10, 1),
    "small_green_pill": (10, 6, 6),
    "large_pill": (21, 8, 8),
    "microsd_card": (15, 11, 1),
    "cable_segment": (82, 4, 4),
    "penny": (19, 19, 1.5),
    "bottle_cap": (30, 30, 13),
    "aa_battery": (50, 14, 14),
    "binder_clip": (25, 24, 19),
    "screw": (32, 9, 9),
    "tape_roll": (36, 36, 13),
}


def test_table_ii_objects_have_the_papers_sizes() -> None:
    assert set(TABLE_II) == set(PAPER_MM)
    for name, mm in PAPER_MM.items():
        spec = CATALOGUE[name]
        assert np.allclose(np.array(spec.size) * 1000, mm)
        assert 0 < spec.mass < 0.05
        assert object_geoms(spec)


def test_penny_is_a_thin_heavy_disc() -> None:
    g = object_geoms(CATALOGUE["penny"])[0]
    assert g.type == "cylinder" and g.size == pytest.approx((0.0095, 0.00075))
    assert CATALOGUE["penny"].mass == pytest.approx(0.0025)


def test_user_spec_and_errors() -> None:
    s = object_spec("eraser", {"shape": "box", "size": [0.04, 0.02, 0.01], "mass": 0.01})
    assert s.kind == "eraser" and s.shape == "box"
    heavier = object_spec("penny", {"mass": 0.01})
    assert heavier.mass == 0.01 and heavier.size == CATALOGUE["penny"].size
    with pytest.raises(InvalidInputError, match="unknown object kind"):
        object_spec("pennny")
    with pytest.raises(InvalidInputError, match="shape"):
        object_spec("x", {"shape": "torus", "size": [0.01, 0.01, 0.01], "mass": 0.01})
    with pytest.raises(InvalidInputError, match="size"):
        object_spec("x", {"shape": "box", "size": [0.01, 2.0, 0.01], "mass": 0.01})
