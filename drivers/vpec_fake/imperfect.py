"""The ``imperfect`` estimator: exact pressure made wrong the way the learned model is wrong.

The bundled VPEC-Net model, force-calibrated, is unbiased on average but about 1 N off at a
given pose, and the error stays with the pose; it reads 0-2.5 N while the fingertips slide or
close at a true 4-8 N; it misses touches at their onset; and its estimate comes a frame or so
late (docs/results.md, *What the learned loop lacks*). This estimator takes an exact one (the
fake rig's, or the sim's ``oracle``) and distorts each frame's pressure in those four ways, all
drawn from one seed, so skills can be tested against an imperfect estimate without a trained
network:

* **pose error**: the force is scaled by ``1 + scale_error * s(x)`` and shifted by
  ``offset_error * o(x)`` N, where ``s`` and ``o`` are smooth random fields (unit spread,
  correlation length ``error_length`` of the image width) over where the contact's centre of
  pressure lies in the image. The same pose always gets the same error. The offset grows from
  0 at no force to its full value at ``offset_ramp`` N (a force calibration maps no pressure
  to 0 N, so a light touch reads light);
* **sliding and closing**: while the contact's centre of pressure moves, or its spread grows or
  shrinks (fingertips closing or opening), faster than ``slide_speed`` m/s on the surface, and
  for ``slide_hold`` s after, the force reads ``slide_gain`` of itself;
* **dropped touches**: at each contact onset, with probability ``drop_probability``, the
  estimate reads no pressure for ``drop_time`` s;
* **latency**: the estimate of ``delay_frames`` frames earlier is returned, stamped with the
  frame it answers.

The pressure image keeps the true image's shape (where the contact is stays right); only its
magnitude is scaled to the distorted force. Each estimate states a ``force_std``, the spread of
the pose error at its force (as a force calibration fitted on still presses would state it:
the sliding under-read and the dropped touches are not in it).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from typing import Any

import numpy as np

from vpec_skills.errors import InvalidInputError
from vpec_skills.force_calibration import CONTACT_N, SPREAD_FLOOR
from vpec_skills.interfaces import PressureEstimator
from vpec_skills.pressure import centre_of_pressure
from vpec_skills.types import Frame, PressureImage

FEATURES = 16
"""Random Fourier features per error field."""


@dataclasses.dataclass(frozen=True)
class Distortion:
    """What the imperfect estimator did to its last frame (:attr:`ImperfectEstimator.last`).

    Attributes:
        true_force: the exact estimator's force (N).
        force: the force returned before the delay (N).
        pose_gain: the pose error's scale factor.
        pose_offset: the pose error's offset applied (N), after its ramp.
        sliding: whether the sliding under-read applied.
        dropped: whether a dropped touch blanked it.
    """

    true_force: float
    force: float
    pose_gain: float = 1.0
    pose_offset: float = 0.0
    sliding: bool = False
    dropped: bool = False


class _Field:
    """A smooth random field of unit spread over image positions (fractions of the width):
    random Fourier features of a squared-exponential covariance with correlation ``length``."""

    def __init__(self, rng: np.random.Generator, length: float) -> None:
        self.omega = rng.normal(0.0, 1.0 / length, size=(FEATURES, 2))
        self.phase = rng.uniform(0.0, 2.0 * math.pi, size=FEATURES)

    def __call__(self, x: np.ndarray) -> float:
        return float(math.sqrt(2.0 / FEATURES) * np.cos(self.omega @ x + self.phase).sum())


def _check(name: str, value: float, low: float, high: float = math.inf,
           closed_high: bool = True) -> float:
    v = float(value)
    inside = low <= v <= high if closed_high else low <= v < high
    if not (math.isfinite(v) and inside):
        upper = "" if math.isinf(high) else f", {'at most' if closed_high else 'under'} {high}"
        raise InvalidInputError(f"{name} must be at least {low}{upper}, got {value!r}")
    return v


class ImperfectEstimator(PressureEstimator):
    """An exact estimator's pressure, distorted as the learned model's is (see the module doc).

    Args:
        driver: the rig's driver, handed to the exact estimator ``base``.
        camera: the rig's camera, likewise (the sim's oracle takes it).
        base: the exact estimator: a plugin name (``fake`` for the fake rig, ``oracle`` for the
            sim) loaded with ``driver`` and ``camera``, or an estimator object.
        seed: draws the error fields and the dropped touches.
        scale_error: spread of the force's scale error across poses (fraction, 0 = none).
        offset_error: spread of the force's offset across poses (N).
        offset_ramp: the force (N) from which the offset applies in full; under it, in
            proportion (0 = in full at any force).
        error_length: the error fields' correlation length (fraction of the image width): poses
            this far apart have nearly independent errors.
        slide_speed: contact motion on the surface (m/s: the centre of pressure's speed and the
            rate its spread changes) above which the sliding under-read applies.
        slide_gain: the fraction of the force read while sliding or closing (0..1).
        slide_hold: how long (s) the under-read lasts after the motion stops.
        drop_probability: chance that a contact onset is missed (0..1).
        drop_time: how long (s) a missed onset reads no pressure.
        delay_frames: frames the estimate comes late (0 = none).
        blind_below: true forces (N) under this read as no pressure (0 = none).
        force_std: the spread (N) each estimate states; None (default) states the pose error's
            spread at its force, ``hypot(scale_error * F, offset_error)``.
    """

    def __init__(
        self,
        driver: Any = None,
        camera: Any = None,
        *,
        base: str | PressureEstimator = "fake",
        seed: int = 0,
        scale_error: float = 0.15,
        offset_error: float = 0.8,
        offset_ramp: float = 1.0,
        error_length: float = 0.15,
        slide_speed: float = 0.004,
        slide_gain: float = 0.25,
        slide_hold: float = 0.2,
        drop_probability: float = 0.5,
        drop_time: float = 0.5,
        delay_frames: int = 1,
        blind_below: float = 0.0,
        force_std: float | None = None,
    ) -> None:
        self.scale_error = _check("scale_error", scale_error, 0.0, 1.0, closed_high=False)
        self.offset_error = _check("offset_error", offset_error, 0.0)
        self.offset_ramp = _check("offset_ramp", offset_ramp, 0.0)
        self.error_length = _check("error_length", error_length, 1e-3)
        self.slide_speed = _check("slide_speed", slide_speed, 0.0)
        self.slide_gain = _check("slide_gain", slide_gain, 0.0, 1.0)
        self.slide_hold = _check("slide_hold", slide_hold, 0.0)
        self.drop_probability = _check("drop_probability", drop_probability, 0.0, 1.0)
        self.drop_time = _check("drop_time", drop_time, 0.0)
        if isinstance(delay_frames, bool) or not isinstance(delay_frames, int) or delay_frames < 0:
            raise InvalidInputError(
                f"delay_frames must be a whole number >= 0, got {delay_frames!r}")
        self.delay_frames = delay_frames
        self.blind_below = _check("blind_below", blind_below, 0.0)
        if force_std is not None:
            _check("force_std", force_std, 0.0)
            if force_std <= 0:
                raise InvalidInputError(f"force_std must be positive (N), got {force_std!r}")
        self.stated_std = force_std
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise InvalidInputError(f"seed must be an int, got {seed!r}")
        self.seed = seed
        self.base = _load_base(base, driver, camera)
        self.gripper = self.base.gripper
        fields = np.random.default_rng([seed, 0])
        self._scale_field = _Field(fields, self.error_length)
        self._offset_field = _Field(fields, self.error_length)
        self._drops = np.random.default_rng([seed, 1])
        self.last: Distortion | None = None
        self._queue: deque[PressureImage] = deque()
        self._prev: tuple[float, np.ndarray, float] | None = None
        self._slide_until = -math.inf
        self._drop_until = -math.inf
        self._in_contact = False

    def open(self) -> None:
        self.base.open()

    def close(self) -> None:
        self.base.close()

    def pose_error(self, cop_px: tuple[float, float], width: int) -> tuple[float, float]:
        """The scale factor and offset (N) at a centre of pressure (px) in an image ``width``
        px wide: what every press there gets."""
        x = np.array(cop_px, dtype=np.float64) / float(width)
        gain = max(0.0, 1.0 + self.scale_error * self._scale_field(x))
        return gain, self.offset_error * self._offset_field(x)

    def estimate(self, frame: Frame) -> PressureImage:
        """The exact estimate of ``frame``, distorted, or an earlier one's with
        ``delay_frames``."""
        true = self.base.estimate(frame)
        out = self._distort(true)
        self._queue.append(out)
        if len(self._queue) <= self.delay_frames:
            late = dataclasses.replace(out, pressure=np.zeros_like(out.pressure), force_std=None)
        else:
            late = self._queue.popleft()
        return dataclasses.replace(late, timestamp=true.timestamp, camera=true.camera,
                                   force_std=self._std(late.force))

    def _distort(self, true: PressureImage) -> PressureImage:
        f, t = true.force, true.timestamp
        cop = centre_of_pressure(true.pressure, true.pixel_area) if f > CONTACT_N else None
        if cop is None:
            self._prev, self._in_contact = None, False
            self.last = Distortion(f, 0.0)
            return dataclasses.replace(true, pressure=np.zeros_like(true.pressure))
        if not self._in_contact and self._drops.random() < self.drop_probability:
            self._drop_until = t + self.drop_time
        self._in_contact = True
        self._track_motion(true, cop, t)
        gain, offset = self.pose_error(cop, true.pressure.shape[1])
        sliding = t < self._slide_until
        dropped = t < self._drop_until
        if self.offset_ramp > 0:
            offset *= min(1.0, f / self.offset_ramp)
        read = max(0.0, f * gain + offset) * (self.slide_gain if sliding else 1.0)
        if dropped or f < self.blind_below:
            read = 0.0
        self.last = Distortion(f, read, gain, offset, sliding, dropped)
        return dataclasses.replace(true, pressure=true.pressure * (read / f))

    def _track_motion(self, true: PressureImage, cop: tuple[float, float], t: float) -> None:
        """Note a slide or a close: the centre of pressure's speed or its spread's rate (m/s)
        over the last frame past ``slide_speed``."""
        u, v = cop
        h, w = true.pressure.shape
        m_per_px = math.sqrt(float(true.pixel_area[min(int(v), h - 1), min(int(u), w - 1)]))
        p = np.where(true.pressure > 0, true.pressure, 0.0) * true.pixel_area
        vv, uu = np.indices(p.shape)
        spread = math.sqrt(float(((uu - u) ** 2 + (vv - v) ** 2).ravel() @ p.ravel() / p.sum()))
        xy = true.image_to_surface(np.array([cop]))[0]
        here = (t, xy, spread * m_per_px)
        if self._prev is not None and t > self._prev[0]:
            dt = t - self._prev[0]
            speed = float(np.hypot(*(xy - self._prev[1]))) / dt
            rate = abs(here[2] - self._prev[2]) / dt
            if max(speed, rate) > self.slide_speed:
                self._slide_until = t + self.slide_hold + 1e-9
        self._prev = here

    def _std(self, force: float) -> float:
        if self.stated_std is not None:
            return self.stated_std
        return max(SPREAD_FLOOR, math.hypot(self.scale_error * force, self.offset_error))


def _load_base(base: str | PressureEstimator, driver: Any, camera: Any) -> PressureEstimator:
    """The exact estimator ``base`` names (loaded with the rig's driver and camera) or is."""
    if isinstance(base, PressureEstimator):
        return base
    if not isinstance(base, str):
        raise InvalidInputError(
            f"base must be an estimator plugin name or an estimator, got {base!r}")
    if base == "imperfect":
        raise InvalidInputError("the imperfect estimator needs an exact base (fake, oracle)")
    from vpec_skills.registry import load_estimator, with_shared

    try:
        return load_estimator(base, **with_shared("vpec_skills.estimators", base,
                                                  driver=driver, camera=camera))
    except InvalidInputError as exc:
        raise InvalidInputError(
            f"the imperfect estimator's base {base!r} does not load on this rig ({exc}); "
            "name the rig's exact estimator with base= (fake on the fake rig, oracle on the "
            "sim)") from exc
