"""Tests of vpec_skills.force_calibration: the monotone fit, its spread and its application."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from vpec_fake import blob_image

from vpec_skills.errors import InvalidInputError
from vpec_skills.force_calibration import (
    ForceCalibration,
    calibration_report,
    fit_force_calibration,
    isotonic,
)


def _pairs(n: int = 2000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """An estimator that reads 1.6x high on light presses, 1.2x on hard ones, noisier with force."""
    rng = np.random.default_rng(seed)
    true = rng.uniform(0.0, 6.0, n)
    gain = 1.6 - 0.4 * true / 6.0
    est = np.clip(true * gain + rng.normal(0, 0.05 + 0.05 * true), 0, None)
    return est, true


def test_isotonic_is_the_closest_non_decreasing_sequence() -> None:
    y = np.array([1.0, 3.0, 2.0, 2.0, 5.0, 4.0])
    fit = isotonic(y)
    assert np.all(np.diff(fit) >= 0)
    assert fit.tolist() == pytest.approx([1.0, 7 / 3, 7 / 3, 7 / 3, 4.5, 4.5])
    assert fit.sum() == pytest.approx(y.sum())


def test_fit_removes_a_force_dependent_bias() -> None:
    est, true = _pairs()
    cal = fit_force_calibration(est, true)
    rep = calibration_report(cal, est, true)
    assert rep["raw_bias"] > 0.8
    assert abs(rep["calibrated_bias"]) < 0.05
    assert rep["calibrated_mae"] < 0.4 * rep["raw_mae"]
    for f in (1.0, 3.0, 5.0):
        assert cal.apply(f * (1.6 - 0.4 * f / 6.0)) == pytest.approx(f, abs=0.15)
    assert np.all(np.diff(cal.estimated) > 0) and np.all(np.diff(cal.true) >= 0)
    assert cal.apply(0.0) == 0.0


def test_spread_grows_with_force_and_is_floored() -> None:
    est, true = _pairs()
    cal = fit_force_calibration(est, true)
    assert cal.std(5.0) > cal.std(1.0)
    assert cal.std(1.0) == pytest.approx(0.05 + 0.05 * 1.0 * 1.4, abs=0.1)
    tight = fit_force_calibration(true, true)
    assert tight.std(2.0) >= 0.02


def test_beyond_the_last_knot_the_last_slope_carries_on() -> None:
    cal = ForceCalibration((0.0, 2.0, 4.0), (0.0, 1.0, 3.0), (1.0,), (0.2,))
    assert cal.apply(6.0) == pytest.approx(5.0)
    assert cal.apply(-1.0) == 0.0


def test_apply_image_scales_the_pressure_and_reports_the_spread() -> None:
    cal = ForceCalibration((0.0, 4.0), (0.0, 2.0), (0.0, 2.0), (0.1, 0.3))
    img = blob_image([(50, 60), (90, 60)], [1.0, 1.0], timestamp=0.0)
    out = cal.apply_image(img)
    assert out.force == pytest.approx(img.force / 2)
    assert out.force_std == pytest.approx(cal.std(out.force))
    assert np.allclose(out.pressure * 2, img.pressure)
    empty = dataclasses.replace(img, pressure=np.zeros_like(img.pressure))
    assert cal.apply_image(empty).force == 0.0


def test_round_trip_and_bad_input() -> None:
    est, true = _pairs(400)
    cal = fit_force_calibration(est, true, source="unit test")
    assert ForceCalibration.from_dict(cal.to_dict()) == cal
    with pytest.raises(InvalidInputError, match="not a force calibration"):
        ForceCalibration.from_dict({"estimated": [0, 1]}, "x.json")
    with pytest.raises(InvalidInputError, match="monotone"):
        ForceCalibration((0.0, 2.0, 1.0), (0.0, 1.0, 2.0), (1.0,), (0.2,))
    with pytest.raises(InvalidInputError, match="only 3 frames in contact"):
        fit_force_calibration([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    with pytest.raises(InvalidInputError, match="estimated forces"):
        fit_force_calibration([1.0, 2.0], [1.0])
