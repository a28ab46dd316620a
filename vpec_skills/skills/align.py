"""Turning the wrist so the fingertips close across an elongated object, not along it.

Fingertips that close along an object longer than their opening cannot straddle it: they land
on its ends, push it aside or slide past it (the AA battery and the cable segment, lying along
the closing axis, docs/notebook/grasp-2026-12-24b.md). The camera gives the object's long axis
on the surface (its mask's principal axis, through the surface homography) and the pressure the
closing axis (the line through the two pressed fingertips), so the wrist's turn between them is
measured, not taken from a robot-to-camera calibration.

Which way a positive wrist yaw turns the fingertips in the surface frame depends on how the
surface frame was calibrated (a board seen from above or mirrored), so :class:`YawAlign` checks
each turn against the next touch and reverses its sense where the tips turned the other way.
Axes repeat every half turn, so a turn near a quarter turn cannot tell: the sense is kept then.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vpec_skills.types import BoolArray, FloatArray, apply_homography

MIN_MASK_PIXELS = 12
"""Fewest mask pixels whose spread says which way an object lies."""


def fold(angle: float) -> float:
    """An axis angle (rad) folded into (-pi/2, pi/2]: an axis has no direction."""
    a = math.fmod(angle + math.pi / 2, math.pi)
    if a <= 0:
        a += math.pi
    return a - math.pi / 2


def object_axis(mask: BoolArray, H: FloatArray) -> tuple[float, float] | None:
    """The long axis of the object under ``mask`` on the surface: (its angle, rad, folded; the
    ratio of its spread along that axis to across it). None for a mask too small to say.

    Args:
        mask: the object's pixels.
        H: the surface -> image homography of the frame the mask came from.
    """
    v, u = np.nonzero(mask)
    if len(u) < MIN_MASK_PIXELS:
        return None
    xy = apply_homography(np.linalg.inv(H), np.column_stack([u, v]).astype(np.float64))
    evals, evecs = np.linalg.eigh(np.cov(xy.T))
    if not np.all(np.isfinite(evals)) or evals[1] <= 0:
        return None
    major = evecs[:, 1]
    ratio = math.sqrt(float(evals[1]) / max(float(evals[0]), 1e-12))
    return fold(math.atan2(float(major[1]), float(major[0]))), ratio


def tips_axis(tips: FloatArray) -> float:
    """The closing axis's angle (rad, folded) through two surface points (2 x 2, m)."""
    d = np.asarray(tips[0], dtype=np.float64) - np.asarray(tips[1], dtype=np.float64)
    return fold(math.atan2(float(d[1]), float(d[0])))


def turn_across(closing: float, long_axis: float) -> float:
    """The turn (rad, in (-pi/2, pi/2]) that puts the closing axis across the long axis."""
    return fold(long_axis + math.pi / 2 - closing)


@dataclass
class YawAlign:
    """Decides the wrist's turns before a close and learns which way they go.

    Attributes:
        elongation: an object whose spread along its long axis is this many times that across
            it is turned across (shorter ones close the same either way).
        tolerance: a closing axis within this (rad) of across the object is left as it is.
        turns: the most turns in one grasp (a second corrects the first's error or sense).
        sense: +1 where a positive wrist yaw turns the tips counter-clockwise in the surface
            frame, -1 where it turns them the other way; learned from each turn.
    """

    elongation: float
    tolerance: float
    turns: int = 2
    sense: float = 1.0
    done: int = 0
    _asked: float | None = None
    _before: float | None = None

    def turn(self, tips: FloatArray, mask: BoolArray | None, H: FloatArray | None) -> float | None:
        """The wrist yaw change (rad) to command before closing, None to close as it is.

        Args:
            tips: the two pressed fingertips' surface points (2 x 2, m), seen this frame.
            mask: the object's detection mask (None: nothing to align with).
            H: the frame's surface -> image homography.
        """
        closing = tips_axis(tips)
        if self._asked is not None and self._before is not None:
            turned = closing - self._before
            if abs(fold(turned + self._asked)) + self.tolerance < abs(fold(turned - self._asked)):
                self.sense = -self.sense
            self._asked = self._before = None
        if mask is None or H is None or self.done >= self.turns:
            return None
        axis = object_axis(mask, H)
        if axis is None or axis[1] < self.elongation:
            return None
        delta = turn_across(closing, axis[0])
        if abs(delta) <= self.tolerance:
            return None
        self.done += 1
        self._asked, self._before = delta, closing
        return self.sense * delta

