"""Visual-only deformation cues, written into the model's geoms just before a render.

Every cue is the finger's own geometry, driven by its mechanical state and never by a contact:
each tendon cup's rubber lip flares and swells with its finger's distal flexure spring torque
(:func:`flare_lips`), the pneumatic bellows swell with inflation (:func:`swell_ribs`), and each
pneumatic tip squashes with its finger's axial spring (:func:`squash_tips`), in the finger's
own material. Nothing here reads the pressure field, a contact force or a contact patch.
Collision geometry is unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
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


def flare_lips(model: Any, data: Any, lips: Sequence[Lip],
               flexures: Sequence[int]) -> None:
    """Flare and swell each cup's lip, in the cup's frame, with its finger's distal flexure
    spring torque (``flexures``: that joint's id per lip), read as a force at
    :data:`FLEXURE_LEVER_M`."""
    m, d = model, data
    for (_cup, lip, size0, z0), j in zip(lips, flexures, strict=True):
        q = int(m.jnt_qposadr[j])
        torque = float(m.jnt_stiffness[j]) * abs(float(d.qpos[q] - m.qpos_spring[q]))
        f = min(max(torque / FLEXURE_LEVER_M, 0.0), LIP_FLARE_MAX_N)
        load = math.sqrt(f / LIP_FLARE_REF_N)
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
