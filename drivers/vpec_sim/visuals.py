"""Visual-only deformation cues, written into the model's geoms just before a render.

The tendon cups' rubber lips flare out and swell with the square root of each cup's force (the
camera's only sight of how hard a stiff finger presses); the pneumatic fingers' bellows swell
with inflation, and each pressed pneumatic segment shows a flattened footprint over its
ground-truth contact patch. Those two read the contact (the cup's force, the patch the pressure
image is made from); with the scene's ``cues="mechanical"`` they read only the finger's own
mechanical state instead: each lip from its finger's distal flexure spring torque
(:func:`flare_lips_mechanical`), each pneumatic tip squashed by its finger's axial spring
(:func:`squash_tips`), in the finger's own material, and no footprint. Collision geometry is
unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import mujoco
import numpy as np

from vpec_sim.model import (
    FLEXURE_LEVER_M,
    FOOT_HALF_HEIGHT,
    FOOT_HIDDEN_Z,
    FOOT_MARGIN,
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


def flare_lips(model: Any, data: Any, lips: Sequence[Lip], forces: Mapping[int, Any]) -> None:
    """Flare and swell each cup's lip with its force (``forces``: cup geom -> (N, ...))."""
    _set_lips(model, data, lips, [forces.get(cup, (0.0,))[0] for cup, *_ in lips])


def flare_lips_mechanical(model: Any, data: Any, lips: Sequence[Lip],
                          flexures: Sequence[int]) -> None:
    """Flare and swell each cup's lip with its finger's distal flexure spring torque
    (``flexures``: that joint's id per lip), read as a force at :data:`FLEXURE_LEVER_M`."""
    m, d = model, data
    loads = []
    for j in flexures:
        q = int(m.jnt_qposadr[j])
        torque = float(m.jnt_stiffness[j]) * abs(float(d.qpos[q] - m.qpos_spring[q]))
        loads.append(torque / FLEXURE_LEVER_M)
    _set_lips(m, d, lips, loads)


def _set_lips(model: Any, data: Any, lips: Sequence[Lip], loads: Sequence[float]) -> None:
    """Each lip flared and swollen for its load (N), in the cup's frame."""
    m, d = model, data
    for (_cup, lip, size0, z0), f_n in zip(lips, loads, strict=True):
        f = min(max(f_n, 0.0), LIP_FLARE_MAX_N)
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
            m.geom_pos[geom] = d.geom_xpos[geom] = (0.0, 0.0, FOOT_HIDDEN_Z)
            continue
        half = radius * (1.0 - 0.5 * s)
        m.geom_size[geom] = (radius * (1.0 + SQUASH_SPREAD * s),) * 2 + (half,)
        rot = d.xmat[body].reshape(3, 3)
        m.geom_pos[geom] = d.geom_xpos[geom] = (
            d.xpos[body] + rot @ np.array([0.0, 0.0, -length - radius + half]))
        d.geom_xmat[geom] = d.xmat[body]


def place_feet(model: Any, data: Any, feet: Sequence[tuple[int, int]], pm: Any) -> None:
    """Place each pneumatic segment's squash footprint over its ground-truth contact patch:
    an ellipse with the patch's centre, orientation and extent (twice its standard
    deviations, as for a filled disc) plus :data:`FOOT_MARGIN`, lying on the surface; hidden
    under the table for a segment not in contact (``pm``: the world's pressure model)."""
    m, d = model, data
    contacts = pm.contacts()
    patches = pm.geom_patches(contacts)
    for seg, foot in feet:
        patch = patches.get(seg)
        if patch is None:
            m.geom_size[foot] = 1e-5
            m.geom_pos[foot] = d.geom_xpos[foot] = (0.0, 0.0, FOOT_HIDDEN_Z)
            continue
        xy, f = patch
        w = f / float(f.sum())
        c = w @ xy
        dev = xy - c
        evals, evecs = np.linalg.eigh((dev * w[:, None]).T @ dev)
        semi = 2.0 * np.sqrt(np.maximum(evals, 0.0)) + FOOT_MARGIN
        yaw = math.atan2(evecs[1, 1], evecs[0, 1])
        m.geom_size[foot] = (semi[1], semi[0], FOOT_HALF_HEIGHT)
        m.geom_pos[foot] = d.geom_xpos[foot] = (c[0], c[1], pm.surface_top(contacts[seg][2]))
        m.geom_quat[foot] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        mujoco.mju_quat2Mat(d.geom_xmat[foot], m.geom_quat[foot])
