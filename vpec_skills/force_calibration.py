"""The estimate as a calibrated force sensor: a monotone map from estimated to true force.

A learned estimator's total force is biased in a way that depends on the force (it reads light
presses high, say), and its scatter grows with the press. :class:`ForceCalibration` holds both:
a non-decreasing piecewise-linear map fitted by isotonic regression (pool-adjacent-violators)
of the true force on the estimated one, and the residual spread (N) as a function of the
calibrated force. Estimators apply it to the force and the pressure image alike (the image is
scaled so it sums to the calibrated force) and report the spread with each
:class:`~vpec_skills.types.PressureImage`, which the pressure filter takes as its measurement
noise.

Fit it on a recording that moves the way the skills move (``vpec calibrate force``): pairs of
estimated and true force, one per frame, the true force from a pressure sensor (a Sensel on
the robot, the simulated one in the sim).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from vpec_skills.errors import InvalidInputError
from vpec_skills.types import FloatArray, PressureImage

FORMAT = "vpec-force-calibration/1"
MIN_PAIRS = 20
"""Fewest in-contact frames a fit accepts."""
CONTACT_N = 0.05
"""Force (N) above which an estimate or a reading counts as contact."""
SPREAD_FLOOR = 0.02
"""Smallest spread (N) a calibration reports: no estimate is exact."""


def isotonic(y: npt.ArrayLike, w: npt.ArrayLike | None = None) -> FloatArray:
    """The non-decreasing sequence closest to ``y`` in weighted least squares (PAVA)."""
    ys = np.asarray(y, dtype=np.float64)
    ws = np.ones_like(ys) if w is None else np.asarray(w, dtype=np.float64)
    means: list[float] = []
    weights: list[float] = []
    counts: list[int] = []
    for yi, wi in zip(ys, ws, strict=True):
        means.append(float(yi))
        weights.append(float(wi))
        counts.append(1)
        while len(means) > 1 and means[-2] > means[-1]:
            w2 = weights[-2] + weights[-1]
            m2 = (means[-2] * weights[-2] + means[-1] * weights[-1]) / w2
            c2 = counts[-2] + counts[-1]
            del means[-1], weights[-1], counts[-1]
            means[-1], weights[-1], counts[-1] = m2, w2, c2
    return np.repeat(np.array(means), counts)


def _knots(x: FloatArray, y: FloatArray, bins: int) -> tuple[FloatArray, FloatArray]:
    """Bin (x, y) into ``bins`` quantile bins of x: each bin's mean x and mean y."""
    order = np.argsort(x, kind="stable")
    xs, ys = x[order], y[order]
    groups = [g for g in np.array_split(np.arange(len(xs)), bins) if len(g)]
    return (np.array([xs[g].mean() for g in groups]), np.array([ys[g].mean() for g in groups]))


@dataclass(frozen=True)
class ForceCalibration:
    """A monotone estimated -> true force map (N) and the residual spread per force.

    Attributes:
        estimated: knots of the estimated force (N), increasing, the first 0.
        true: the true force at each knot (N), non-decreasing, the first 0.
        spread_force: calibrated forces (N) at which the spread is known, increasing.
        spread: the residual standard deviation (N) at each of them.
        frames: frames the fit used.
        source: what it was fitted on (a recording's path, in words).
    """

    estimated: tuple[float, ...]
    true: tuple[float, ...]
    spread_force: tuple[float, ...]
    spread: tuple[float, ...]
    frames: int = 0
    source: str = ""

    def __post_init__(self) -> None:
        e, t = np.asarray(self.estimated, float), np.asarray(self.true, float)
        if e.ndim != 1 or e.shape != t.shape or len(e) < 2:
            raise InvalidInputError("a force calibration needs at least two (estimated, true) "
                                    f"knots of equal count, got {len(e)} and {len(t)}")
        if not (np.all(np.isfinite(e)) and np.all(np.isfinite(t))):
            raise InvalidInputError("force calibration knots must be finite")
        if np.any(np.diff(e) <= 0) or np.any(np.diff(t) < 0):
            raise InvalidInputError("force calibration knots must increase (estimated) and not "
                                    "decrease (true): the map must be monotone")
        sf, sp = np.asarray(self.spread_force, float), np.asarray(self.spread, float)
        if sf.ndim != 1 or sf.shape != sp.shape or len(sf) < 1:
            raise InvalidInputError("the spread needs one value per spread_force knot")
        if np.any(np.diff(sf) <= 0) or not np.all(np.isfinite(sp)) or np.any(sp <= 0):
            raise InvalidInputError("spread knots must increase and spreads be positive")

    def apply(self, force: float) -> float:
        """The true force (N) an estimated ``force`` stands for; beyond the last knot the
        last segment's slope carries on."""
        e, t = self.estimated, self.true
        f = max(0.0, float(force))
        if f <= e[-1]:
            return float(np.interp(f, e, t))
        slope = (t[-1] - t[-2]) / (e[-1] - e[-2])
        return float(t[-1] + slope * (f - e[-1]))

    def std(self, force: float) -> float:
        """Residual spread (N) at calibrated ``force``, held constant beyond the knots."""
        return max(SPREAD_FLOOR, float(np.interp(force, self.spread_force, self.spread)))

    def apply_image(self, pimg: PressureImage) -> PressureImage:
        """``pimg`` scaled to sum to the calibrated force, with that force's spread attached."""
        raw = pimg.force
        cal = self.apply(raw)
        scale = cal / raw if raw > 1e-9 else 1.0
        return dataclasses.replace(pimg, pressure=pimg.pressure * scale, force_std=self.std(cal))

    def to_dict(self) -> dict[str, Any]:
        """A JSON- and checkpoint-safe dict (plain floats and strings only)."""
        return {"format": FORMAT, "estimated": list(self.estimated), "true": list(self.true),
                "spread_force": list(self.spread_force), "spread": list(self.spread),
                "frames": self.frames, "source": self.source}

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], where: str = "force calibration"
                  ) -> ForceCalibration:
        """Read :meth:`to_dict`'s form; a clear error naming ``where`` when it is not one."""
        if not isinstance(doc, Mapping) or doc.get("format") != FORMAT:
            raise InvalidInputError(f"{where} is not a force calibration (format {FORMAT!r})")
        try:
            return cls(
                estimated=tuple(float(v) for v in doc["estimated"]),
                true=tuple(float(v) for v in doc["true"]),
                spread_force=tuple(float(v) for v in doc["spread_force"]),
                spread=tuple(float(v) for v in doc["spread"]),
                frames=int(doc.get("frames", 0)),
                source=str(doc.get("source", "")),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise InvalidInputError(f"{where} is malformed: {exc}") from exc


def fit_force_calibration(
    estimated: Sequence[float] | FloatArray,
    true: Sequence[float] | FloatArray,
    bins: int = 24,
    spread_bins: int = 8,
    source: str = "",
) -> ForceCalibration:
    """Fit :class:`ForceCalibration` to per-frame (estimated, true) force pairs (N).

    Only frames in which both forces show contact (above :data:`CONTACT_N`) enter the fit: a
    missed touch (estimate 0, true force > 0) or a phantom (the reverse) is a detection error,
    which the contact logic handles; mixing them in would pull the map up near zero, so a
    faint estimate would read as a firm press. The map is the isotonic regression of the true
    force on the estimated one, averaged into ``bins`` quantile knots and anchored at (0, 0);
    the spread is the residuals' standard deviation in ``spread_bins`` quantile bins of the
    calibrated force, made non-decreasing.
    """
    e = np.asarray(estimated, dtype=np.float64).ravel()
    t = np.asarray(true, dtype=np.float64).ravel()
    if e.shape != t.shape:
        raise InvalidInputError(f"{len(e)} estimated forces but {len(t)} true ones")
    ok = np.isfinite(e) & np.isfinite(t)
    e, t = np.clip(e[ok], 0, None), np.clip(t[ok], 0, None)
    keep = (e > CONTACT_N) & (t > CONTACT_N)
    e, t = e[keep], t[keep]
    if len(e) < MIN_PAIRS:
        raise InvalidInputError(
            f"only {len(e)} frames in contact to fit a calibration on (at least {MIN_PAIRS}): "
            "record presses across the whole force range"
        )
    order = np.argsort(e, kind="stable")
    e, t = e[order], t[order]
    fitted = isotonic(t)
    ke, kt = _knots(e, fitted, max(2, min(bins, len(e) // 5)))
    ke, kt = np.concatenate([[0.0], ke]), np.concatenate([[0.0], np.maximum.accumulate(kt)])
    uniq = np.concatenate([[True], np.diff(ke) > 1e-9])
    ke, kt = ke[uniq], kt[uniq]
    cal = np.interp(e, ke, kt)
    resid = t - cal
    sf, sr = _knots(cal, resid**2, max(1, min(spread_bins, len(e) // 10)))
    spread = np.maximum.accumulate(np.sqrt(np.maximum(sr, 0.0)))
    sf = np.maximum.accumulate(sf) + np.arange(len(sf)) * 1e-9
    return ForceCalibration(
        estimated=tuple(float(v) for v in ke),
        true=tuple(float(v) for v in kt),
        spread_force=tuple(float(v) for v in sf),
        spread=tuple(float(max(SPREAD_FLOOR, v)) for v in spread),
        frames=len(e),
        source=source,
    )


def calibration_report(cal: ForceCalibration, estimated: FloatArray, true: FloatArray
                       ) -> dict[str, Any]:
    """How far the raw and the calibrated estimates sit from the truth (N), in contact."""
    e = np.asarray(estimated, float)
    t = np.asarray(true, float)
    seen = np.isfinite(e) & np.isfinite(t) & ((e > CONTACT_N) | (t > CONTACT_N))
    ok = seen & (e > CONTACT_N) & (t > CONTACT_N)
    missed = int(np.sum(seen & (e <= CONTACT_N)))
    phantom = int(np.sum(seen & (t <= CONTACT_N)))
    e, t = e[ok], t[ok]
    c = np.array([cal.apply(v) for v in e])
    return {
        "frames": len(e),
        "missed_frames": missed,
        "phantom_frames": phantom,
        "raw_mae": float(np.mean(np.abs(e - t))) if len(e) else math.nan,
        "calibrated_mae": float(np.mean(np.abs(c - t))) if len(e) else math.nan,
        "raw_bias": float(np.mean(e - t)) if len(e) else math.nan,
        "calibrated_bias": float(np.mean(c - t)) if len(e) else math.nan,
    }
