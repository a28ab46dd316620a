"""Where the fingertips are after they left the table, from where they touched and the joints.

While the fingertips press, the pressure image shows them on the surface. When they touch,
:meth:`FingertipKinematics.anchor` keeps those two surface points and the joints; afterwards
:meth:`FingertipKinematics.points` moves them with the joint state: the lift raises them, the
gripper closes them toward their midpoint (never past it), the base and the arm carry them along
the surface's x and y (the rigid robot's axes, as
:func:`~vpec_skills.skills.points.kinematic_jacobian` takes them). Their silhouette
(:func:`vpec_skills.silhouette.fingertip_silhouette`) is what a detector sets aside to find an
object whose image touches the fingertips'.

:func:`tracked_gap` reads the other way, from the pressure alone: how far apart the pressed
fingertips are now, wherever the joints say they should be (tips stuck on the table stay put
while the gripper closes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vpec_skills.silhouette import fingertip_silhouette
from vpec_skills.skills.context import Observation
from vpec_skills.types import BoolArray, FloatArray, apply_homography

TIP_RADIUS = 0.013
"""Radius (m) of the cylinder masked around each fingertip: the tendon gripper's 9.5 mm cup and
a margin, since the pressure's tracks place each tip within about 6 mm and the tips closed on
nothing bend past each other (sim, AA battery, docs/notebook/grasp-2026-12-23.md)."""
TIP_HEIGHT = 0.012
"""Height (m) of that cylinder above the fingertip's lowest point (the cup and its stem)."""


def pressed_tips(obs: Observation, now: bool = True) -> FloatArray | None:
    """The surface points (2 x 2, m) of the two fingertips the pressure shows, seen this very
    frame where ``now``; None with fewer than two or an uncalibrated frame."""
    s, H = obs.state, obs.homography
    tracks = [t for t in (s.left, s.right) if t is not None and not (now and t.missed)]
    if H is None or len(tracks) < 2:
        return None
    px = np.array([t.position for t in tracks], dtype=np.float64)
    return apply_homography(np.linalg.inv(H), px)


def tracked_gap(obs: Observation) -> float | None:
    """Distance (m) on the surface between the two fingertips the pressure shows this frame;
    None unless both are seen now on a calibrated frame."""
    xy = pressed_tips(obs, now=True)
    return None if xy is None else float(np.linalg.norm(xy[0] - xy[1]))


@dataclass
class FingertipKinematics:
    """The fingertips' surface points at the close, moved with the joints since."""

    tips: FloatArray | None = None
    lift: float = 0.0
    aperture: float = 0.0
    base: float = 0.0
    arm: float = 0.0

    def anchor(self, obs: Observation) -> bool:
        """Keep where the fingertips touch now (both tracks seen, a calibrated frame); False
        when the pressure shows fewer than two."""
        tips = pressed_tips(obs, now=False)
        if tips is None:
            return False
        self.tips = tips
        self.lift = obs.robot.positions.get("lift", 0.0)
        self.aperture = obs.robot.positions.get("gripper", 0.0)
        self.base = obs.robot.positions.get("base", 0.0)
        self.arm = obs.robot.positions.get("arm", 0.0)
        return True

    def points(self, obs: Observation) -> FloatArray | None:
        """The fingertips' lowest points now (2 x 3, surface frame, m), None before an anchor."""
        if self.tips is None:
            return None
        lift = obs.robot.positions.get("lift", self.lift)
        ap = obs.robot.positions.get("gripper", self.aperture)
        mid = self.tips.mean(axis=0)
        half = self.tips - mid
        gap0 = float(2 * np.linalg.norm(half[0]))
        gap = max(gap0 + (ap - self.aperture), 0.0)
        scale = gap / gap0 if gap0 > 1e-6 else 0.0
        shift = (obs.robot.positions.get("base", self.base) - self.base,
                 obs.robot.positions.get("arm", self.arm) - self.arm)
        xy = mid + half * scale + np.array(shift)
        z = np.full((len(xy), 1), max(0.0, lift - self.lift))
        out: FloatArray = np.hstack([xy, z])
        return out

    def span(self, mask: BoolArray, H: FloatArray, radius: float) -> float | None:
        """The gap (m) at which two round fingertips of ``radius``, closing along the line
        through the anchored tips, meet the surface under ``mask`` (an object's pixels): each
        stops where its rim first touches a point of it. None before an anchor, or where no
        point of the mask lies within ``radius`` of the line."""
        if self.tips is None:
            return None
        axis = self.tips[0] - self.tips[1]
        n = float(np.linalg.norm(axis))
        v, u = np.nonzero(mask)
        if n < 1e-6 or len(u) == 0:
            return None
        xy = apply_homography(np.linalg.inv(H), np.column_stack([u, v]).astype(np.float64))
        xy = xy - self.tips.mean(axis=0)
        along, across = xy @ (axis / n), xy @ (np.array([-axis[1], axis[0]]) / n)
        near = np.abs(across) < radius
        if not near.any():
            return None
        lead = radius - np.sqrt(radius**2 - across[near] ** 2)
        return max(0.0, float((along[near] - lead).max() - (along[near] + lead).min()))

    def silhouette(self, obs: Observation) -> BoolArray | None:
        """The fingertips' pixels in this frame, None before an anchor."""
        pts = self.points(obs)
        if pts is None:
            return None
        return fingertip_silhouette(obs.frame, pts.tolist(), TIP_RADIUS, TIP_HEIGHT)
