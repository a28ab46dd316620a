"""The gripper's own silhouette in the image, from the camera's calibration and the joint state.

A calibrated camera's surface homography ``H`` and intrinsics ``K`` give its pose over the
surface (``H ~ K [r1 r2 t]``), so any point the robot's kinematics place above the surface
projects into the image. The fingertips' points come from where they touched (the pressure
image shows them on the surface) moved by the joints since (the lift raises them; the gripper
closes them toward their midpoint). Their silhouette is each fingertip's cylinder, projected:
the pixels a detector should set aside, so an object whose image touches the fingertips' is
told from them.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
import numpy.typing as npt

from vpec_skills.errors import InvalidInputError
from vpec_skills.types import BoolArray, FloatArray, Frame


def camera_pose(K: npt.ArrayLike, H: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Rotation ``R`` (3 x 3) and translation ``t`` of the surface frame in the camera's, from
    the intrinsics and the surface -> image homography; the surface's +z points toward the
    camera (up, off the table)."""
    Kinv = np.linalg.inv(np.asarray(K, dtype=np.float64))
    M = Kinv @ np.asarray(H, dtype=np.float64)
    scale = 1.0 / float(np.linalg.norm(M[:, 0]))
    r1, r2, t = scale * M[:, 0], scale * M[:, 1], scale * M[:, 2]
    if t[2] < 0:
        r1, r2, t = -r1, -r2, -t
    r3 = np.cross(r1, r2)
    R = np.column_stack([r1, r2, r3])
    if float((-R.T @ t)[2]) < 0:
        R[:, 2] = -r3
    return R, t


def project(frame: Frame, points: npt.ArrayLike) -> FloatArray:
    """Pixels (N, 2) of surface-frame points (N, 3, m; z up) in a calibrated frame.

    Raises:
        InvalidInputError: the frame has no intrinsics or no homography.
    """
    if frame.intrinsics is None or frame.homography is None:
        raise InvalidInputError("projecting needs a frame with intrinsics and a homography")
    K = frame.intrinsics.K
    R, t = camera_pose(K, frame.homography)
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    cam = P @ R.T + t
    uvw = cam @ np.asarray(K).T
    out: FloatArray = uvw[:, :2] / uvw[:, 2:3]
    return out


def fingertip_silhouette(frame: Frame, tips: Sequence[Sequence[float]], radius: float,
                         height: float) -> BoolArray:
    """The pixels of vertical cylinders (``radius``, ``height``, m) standing on each fingertip
    point (x, y, z of its lowest point, surface frame) in ``frame``; all False for a frame
    without calibration."""
    w, h = frame.size
    mask = np.zeros((h, w), np.uint8)
    if frame.intrinsics is None or frame.homography is None or not len(tips):
        return mask.astype(bool)
    ang = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)
    ring = np.column_stack([radius * np.cos(ang), radius * np.sin(ang)])
    for x, y, z in tips:
        pts = [(x + dx, y + dy, z + dz) for dz in (0.0, height) for dx, dy in ring]
        uv = project(frame, pts)
        if not np.all(np.isfinite(uv)):
            continue
        hull = cv2.convexHull(np.round(uv).astype(np.int32))
        cv2.fillConvexPoly(mask, hull, 1)
    return mask.astype(bool)
