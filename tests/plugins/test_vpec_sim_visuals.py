"""The visual deformation cues: with ``cues="mechanical"`` no cue reads the pressure field or
the contact patch, only the finger's own mechanical state; by default only the tendon lips still
read the cups' contact forces."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
import pytest
from vpec_sim.world import World

PRESS_M = 0.046
"""Lift travel from the start (4 cm above the surface) that presses the fingers a few newtons."""


class _NoContact:
    """Stands in for the ground-truth pressure model: any use of it fails the test."""

    def __getattr__(self, name: str) -> Any:
        raise AssertionError(f"a visual cue read the pressure model ({name})")


def _cue_geoms(w: World) -> list[int]:
    m = w.model
    return [g for g in range(m.ngeom) if m.geom(g).name.endswith(("_lip", "_bulge"))]


def _cues(w: World) -> np.ndarray:
    w._visuals_stale = True
    w.update_visuals()
    g = _cue_geoms(w)
    return np.concatenate([w.model.geom_size[g].ravel(), w.data.geom_xpos[g].ravel()])


def _pressed(gripper: str, depth: float, cues: str = "mechanical") -> World:
    w = World(f"{gripper}_sensor", seed=0, cues=cues)
    w.command("lift", w.positions()["lift"] - depth)
    w.advance(1.2)
    return w


@pytest.mark.parametrize(("gripper", "cues"), [("tendon", "mechanical"),
                                               ("pneumatic", "mechanical"),
                                               ("pneumatic", "contact")])
def test_cues_follow_the_finger_not_the_contact(gripper: str, cues: str) -> None:
    """The pressed world's cues come back the same from its joint state alone (kinematics, no
    collision, the pressure model replaced by one that fails on use), and they grow with the
    press; the pneumatic cues are mechanical whatever the scene says."""
    w = _pressed(gripper, PRESS_M, cues)
    assert w.ground_truth().force > 1.0
    mujoco.mj_forward(w.model, w.data)
    pressed = _cues(w)
    bare = World(f"{gripper}_sensor", seed=0, cues=cues)
    bare.data.qpos[:] = w.data.qpos
    bare.data.ctrl[:] = w.data.ctrl
    mujoco.mj_kinematics(bare.model, bare.data)
    assert bare.data.ncon == 0
    bare._pressure = _NoContact()
    assert np.allclose(_cues(bare), pressed, atol=1e-9)
    light = _cues(_pressed(gripper, 0.03, cues))
    assert not np.allclose(light, pressed, atol=1e-4)


@pytest.mark.parametrize("gripper", ["tendon", "pneumatic"])
def test_every_cue_is_part_of_a_finger(gripper: str) -> None:
    """The cue geoms are one per fingertip (a cup's lip, a pneumatic tip's bulge), each drawn
    on its own finger: no footprint or other shape is laid on the surface over a contact."""
    w = _pressed(gripper, PRESS_M, "contact")
    _cues(w)
    m, d = w.model, w.data
    assert not [m.geom(g).name for g in range(m.ngeom) if "foot" in m.geom(g).name]
    cues = _cue_geoms(w)
    assert len(cues) == 2
    tips = [d.site_xpos[s] for s in w._tip_site]
    for g in cues:
        assert min(float(np.linalg.norm(d.geom_xpos[g] - t)) for t in tips) < 0.015


def test_the_default_tendon_lips_still_read_the_contact() -> None:
    """By default the tendon lips grow from each cup's contact force (what the bundled tendon
    model was trained on); when the default becomes the mechanical lip this test goes."""
    w = World("tendon_sensor", seed=0)
    w._pressure = _NoContact()
    with pytest.raises(AssertionError, match="read the pressure model"):
        _cues(w)


def test_a_mechanical_lip_in_the_air_is_at_rest() -> None:
    """The flexure's hanging load (the finger's own weight) does not flare the lip."""
    w = World("tendon_sensor", seed=0, cues="mechanical")
    _cues(w)
    for _cup, lip, size0, _z0 in w._lips:
        assert w.model.geom_size[lip, 0] == pytest.approx(size0[0], abs=1e-6)
