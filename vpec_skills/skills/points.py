"""The image point a skill servos and the geometry of paths on the surface.

:func:`servo_point` picks the servoed point (pressure maximum, fingertip mean, centre of
pressure) and :func:`truth_point` its ground-truth counterpart; the path helpers measure and walk
polylines; :func:`kinematic_jacobian` is the image Jacobian a rigid robot with a calibrated
camera would use.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from vpec_skills.control import ImageJacobian
from vpec_skills.errors import InvalidInputError
from vpec_skills.skills.context import Observation
from vpec_skills.types import FloatArray, PressureState, apply_homography

POINTS = ("peak", "fingertips", "cop")


def servo_point(state: PressureState, point: str) -> tuple[float, float] | None:
    """The image point (u, v) a skill servos: "peak", "fingertips" (mean) or "cop".

    "peak" uses the filtered fingertip track nearest the raw pressure maximum, so it is smooth
    but still follows whichever tip presses hardest.
    """
    if point == "fingertips":
        return state.fingertip_mean
    if point == "cop":
        return state.cop
    if state.peak_max is None:
        return None
    tracks = [t for t in (state.left, state.right) if t is not None and t.missed == 0]
    if not tracks:
        return state.peak_max
    pu, pv = state.peak_max
    best = min(tracks, key=lambda t: (t.position[0] - pu) ** 2 + (t.position[1] - pv) ** 2)
    return best.position


def truth_point(
    obs: Observation, point: str, estimate_px: tuple[float, float] | None = None
) -> tuple[float, float] | None:
    """The ground-truth counterpart (surface m) of the servoed point, when the world knows it.

    "fingertips" = mean of the two true tip contacts (None while only one touches), "cop" = the
    true centre of pressure, "peak" =
    the true tip nearest the estimate (or the centre of pressure without one).
    """
    tr = obs.truth
    if tr is None:
        return None
    tips = np.asarray(tr.fingertips, dtype=np.float64).reshape(-1, 2)
    if point == "cop" or len(tips) == 0:
        return tr.cop
    if point == "fingertips":
        if len(tips) < 2:
            return None
        c = tips.mean(axis=0)
        return float(c[0]), float(c[1])
    H = obs.homography
    if estimate_px is None or H is None or len(tips) == 1:
        t0 = tips[0] if len(tips) == 1 else tips.mean(axis=0)
        return float(t0[0]), float(t0[1])
    est = apply_homography(np.linalg.inv(H), estimate_px)[0]
    best = tips[int(np.argmin(np.linalg.norm(tips - est, axis=1)))]
    return float(best[0]), float(best[1])


def polyline_distance(points: npt.ArrayLike, path: npt.ArrayLike) -> FloatArray:
    """Distance of each point (N, 2) to the polyline ``path`` (K, 2)."""
    P = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    L = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if len(L) == 1:
        out: FloatArray = np.linalg.norm(P - L[0], axis=1).astype(np.float64)
        return out
    a, b = L[:-1], L[1:]
    ab = b - a
    denom = np.maximum((ab**2).sum(1), 1e-12)
    t = np.clip(((P[:, None, :] - a[None]) * ab[None]).sum(2) / denom[None], 0.0, 1.0)
    proj = a[None] + t[..., None] * ab[None]
    d = np.linalg.norm(P[:, None, :] - proj, axis=2)
    return np.asarray(d.min(axis=1), dtype=np.float64)


def point_along(path: FloatArray, s: float) -> FloatArray:
    """The point at arc length ``s`` along ``path`` (clamped to its ends)."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    if len(seg) == 0 or s <= 0:
        return np.array(path[0], dtype=np.float64)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if s >= cum[-1]:
        return np.array(path[-1], dtype=np.float64)
    i = int(np.searchsorted(cum, s, side="right") - 1)
    f = (s - cum[i]) / max(seg[i], 1e-12)
    return np.asarray(path[i] + f * (path[i + 1] - path[i]), dtype=np.float64)


def px_per_metre(homography: npt.ArrayLike, at_px: npt.ArrayLike) -> float:
    """Local image scale (px per m) of the surface around an image point."""
    H = np.asarray(homography, dtype=np.float64)
    xy = apply_homography(np.linalg.inv(H), at_px)[0]
    d = 0.005
    pts = apply_homography(H, np.array([xy, xy + np.array([d, 0.0]), xy + np.array([0.0, d])]))
    return float(np.mean([np.linalg.norm(pts[1] - pts[0]), np.linalg.norm(pts[2] - pts[0])]) / d)


def kinematic_jacobian(
    homography: npt.ArrayLike,
    at_xy: npt.ArrayLike,
    axes: npt.ArrayLike = ((1.0, 0.0), (0.0, 1.0)),
) -> FloatArray:
    """Image Jacobian (2 x n, px/m) of joints that move the contact along surface ``axes``.

    ``axes`` has one row per joint: the surface direction (x, y) a unit joint motion moves the
    contact (base = +x, arm = +y by default). This is what a rigid robot with a calibrated
    camera would use; a soft gripper's contact does not follow it exactly.
    """
    H = np.asarray(homography, dtype=np.float64)
    xy = np.asarray(at_xy, dtype=np.float64).reshape(2)
    A = np.asarray(axes, dtype=np.float64).reshape(-1, 2)
    d = 1e-4
    p0 = apply_homography(H, xy)[0]
    cols = [(apply_homography(H, xy + d * a)[0] - p0) / d for a in A]
    return np.asarray(np.stack(cols, axis=1), dtype=np.float64)


def kinematic_at_contact(
    obs: Observation, point: str = "fingertips", joints: tuple[str, str] = ("base", "arm")
) -> ImageJacobian:
    """:func:`kinematic_jacobian` at the current contact point (needs a homography)."""
    H = obs.homography
    M = servo_point(obs.state, point) or obs.state.cop
    if H is None or M is None:
        raise InvalidInputError("a kinematic Jacobian needs a calibrated camera and a contact")
    xy = apply_homography(np.linalg.inv(H), M)[0]
    return ImageJacobian(kinematic_jacobian(H, xy), joints)
