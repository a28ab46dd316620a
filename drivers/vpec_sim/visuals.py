"""Visual-only deformation cues, written into the model's geoms just before a render.

Every cue is the finger's own geometry, driven by its mechanical state: each tendon cup's
rubber lip flares and swells with its finger's distal flexure spring torque (:func:`flare_lips`),
the pneumatic bellows swell with inflation (:func:`swell_ribs`), and each pneumatic tip
squashes with its finger's axial spring (:func:`squash_tips`), in the finger's own material.
One exception remains, the scene's default (``cues: contact``): the tendon lip grows from the
cup's true contact force (:func:`flare_lips_by_force`), the cue the bundled tendon model was
trained on; on the flexure-driven lip that model holds the demo's penny on 1 of 3 seeds.
Collision geometry is unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from vpec_sim.model import (
    BULGE_HIDDEN_Z,
    FLEXURE_LEVER_M,
    LIP_FLARE,
    LIP_FLARE_MAX_N,
    LIP_FLARE_REF_N,
    LIP_SWELL,
    SQUASH_MIN,
    SQUASH_REF_M,
    SQUASH_SPREAD,
)

Lip = tuple[int, int, np.ndarray, float]
"""(cup geom, lip geom, the lip's rest size, its rest height on the cup)."""


def spring_torque(model: Any, data: Any, joint: int) -> float:
    """A hinge joint's spring torque k (q - q_rest) now (N m)."""
    q = int(model.jnt_qposadr[joint])
    return float(model.jnt_stiffness[joint]) * float(data.qpos[q] - model.qpos_spring[q])


def flare_lips(model: Any, data: Any, lips: Sequence[Lip], flexures: Sequence[int],
               hanging: Sequence[float]) -> None:
    """Flare and swell each cup's lip with the press its finger's distal flexure carries
    (``flexures``: that joint's id per lip): its spring torque beyond the one it hangs at under
    the finger's own weight (``hanging``, N m; a press bends it the other way), read as a force
    at :data:`FLEXURE_LEVER_M`. A finger in the air shows its lip at rest."""
    _set_lips(model, data, lips, [(spring_torque(model, data, j) - rest) / FLEXURE_LEVER_M
                                  for j, rest in zip(flexures, hanging, strict=True)])


def flare_lips_by_force(model: Any, data: Any, lips: Sequence[Lip],
                        forces: Mapping[int, Any]) -> None:
    """Flare and swell each cup's lip with its true contact force (``forces``: cup geom ->
    (N, ...)): the scene's default cue, which reads the contact, not the finger."""
    _set_lips(model, data, lips, [forces.get(cup, (0.0,))[0] for cup, *_ in lips])


def _set_lips(model: Any, data: Any, lips: Sequence[Lip], loads: Sequence[float]) -> None:
    """Each lip flared and swollen for its load (N), in the cup's frame."""
    m, d = model, data
    for (_cup, lip, size0, z0), f_n in zip(lips, loads, strict=True):
        load = math.sqrt(min(max(f_n, 0.0), LIP_FLARE_MAX_N) / LIP_FLARE_REF_N)
        m.geom_size[lip, 0] = size0[0] + LIP_FLARE * load
        m.geom_size[lip, 1] = size0[1] + LIP_SWELL * load
        m.geom_pos[lip, 2] = z0 + LIP_SWELL * load
        body = m.geom_bodyid[lip]
        d.geom_xpos[lip] = d.xpos[body] + d.xmat[body].reshape(3, 3) @ m.geom_pos[lip]


def swell_ribs(model: Any, ribs: Sequence[tuple[int, np.ndarray]], pressure: float) -> None:
    """Swell the pneumatic bellows' ribs with the inflation ``pressure`` (fraction of full)."""
    for rib, size0 in ribs:
        model.geom_size[rib, 0] = size0[0] * (1.0 + 0.4 * pressure)
        model.geom_size[rib, 1] = size0[1] * (1.0 + 0.15 * pressure)


Tip = tuple[int, int, int, float, float, float]
"""(bulge geom, squash joint's qpos address, distal link body, the spring's hanging length, the
finger's radius there, the link's length): one pneumatic finger's squashed tip."""


def squash_tips(model: Any, data: Any, tips: Sequence[Tip]) -> None:
    """Squash each pneumatic finger's tip by its axial spring's compression past its hanging
    length: the distal link's rounded end flattens into a bulge of the finger's silicone that
    spreads by :data:`SQUASH_SPREAD` of the finger's radius at :data:`SQUASH_REF_M` of
    compression, its bottom where the end's bottom was (the rest of the finger's deformation is
    its links' own bending). Never reads a contact."""
    m, d = model, data
    for geom, qadr, body, rest, radius, length in tips:
        s = min(max((float(d.qpos[qadr]) - rest) / SQUASH_REF_M, 0.0), 1.0)
        if s < SQUASH_MIN:
            m.geom_size[geom] = 1e-5
            m.geom_pos[geom] = d.geom_xpos[geom] = (0.0, 0.0, BULGE_HIDDEN_Z)
            continue
        half = radius * (1.0 - 0.5 * s)
        m.geom_size[geom] = (radius * (1.0 + SQUASH_SPREAD * s),) * 2 + (half,)
        rot = d.xmat[body].reshape(3, 3)
        m.geom_pos[geom] = d.geom_xpos[geom] = (
            d.xpos[body] + rot @ np.array([0.0, 0.0, -length - radius + half]))
        d.geom_xmat[geom] = d.xmat[body]
