"""Object poses in the world: read an object's (x, y, z, yaw), or teleport it to rest."""

from __future__ import annotations

import math
from typing import Any

import mujoco


def object_pose(data: Any, body: int) -> tuple[float, float, float, float]:
    """(x, y, z, yaw) of free body ``body`` in the surface frame."""
    d = data
    x, y, z = (float(v) for v in d.xpos[body])
    w, qx, qy, qz = d.xquat[body]
    yaw = math.atan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
    return x, y, z, yaw


def set_object_pose(model: Any, data: Any, body: int, x: float, y: float, z: float,
                    yaw: float) -> None:
    """Teleport free body ``body`` to (x, y, z) with ``yaw``, at rest, and recompute poses."""
    jnt = int(model.body_jntadr[body])
    qa = int(model.jnt_qposadr[jnt])
    va = int(model.jnt_dofadr[jnt])
    d = data
    d.qpos[qa : qa + 3] = (x, y, z)
    d.qpos[qa + 3 : qa + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    d.qvel[va : va + 6] = 0.0
    mujoco.mj_forward(model, d)
