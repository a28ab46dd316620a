"""The visual deformation cues: with ``cues="mechanical"`` no cue reads the pressure field or the
contact patch, only the finger's own mechanical state; the default cues still read them."""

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
    return [g for g in range(m.ngeom) if m.geom(g).name.endswith(("_lip", "_foot5"))]


def _cues(w: World) -> np.ndarray:
    w._visuals_stale = True
    w.update_visuals()
    g = _cue_geoms(w)
    return np.concatenate([w.model.geom_size[g].ravel(), w.data.geom_xpos[g].ravel()])


def _pressed(gripper: str, cues: str, depth: float) -> World:
    w = World(f"{gripper}_sensor", seed=0, cues=cues)
    w.command("lift", w.positions()["lift"] - depth)
    w.advance(1.2)
    return w


@pytest.mark.parametrize("gripper", ["tendon", "pneumatic"])
def test_mechanical_cues_follow_the_finger_not_the_contact(gripper: str) -> None:
    """The pressed world's cues come back the same from its joint state alone (kinematics, no
    collision, the pressure model replaced by one that fails on use), and they grow with the
    press."""
    w = _pressed(gripper, "mechanical", PRESS_M)
    assert w.ground_truth().force > 1.0
    mujoco.mj_forward(w.model, w.data)
    pressed = _cues(w)
    bare = World(f"{gripper}_sensor", seed=0, cues="mechanical")
    bare.data.qpos[:] = w.data.qpos
    bare.data.ctrl[:] = w.data.ctrl
    mujoco.mj_kinematics(bare.model, bare.data)
    assert bare.data.ncon == 0
    bare._pressure = _NoContact()
    assert np.allclose(_cues(bare), pressed, atol=1e-9)
    light = _cues(_pressed(gripper, "mechanical", 0.03))
    assert not np.allclose(light, pressed, atol=1e-4)


@pytest.mark.parametrize("gripper", ["tendon", "pneumatic"])
def test_default_cues_still_read_the_contact(gripper: str) -> None:
    """The default cues are the ones the bundled models were trained on: the tendon lips from
    each cup's contact force, the pneumatic footprints over the contact patch. When the default
    becomes the mechanical cues this test goes, and the one above holds for every world."""
    w = World(f"{gripper}_sensor", seed=0)
    w._pressure = _NoContact()
    with pytest.raises(AssertionError, match="read the pressure model"):
        _cues(w)
