"""Tests of vpec_skills.filters.PressureFilter on hand-made pressure images."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from vpec_fake import blob_image

from vpec_skills.errors import InvalidInputError
from vpec_skills.filters import FilterConfig, PressureFilter


def test_constant_force_is_tracked_and_noise_reduced() -> None:
    rng = np.random.default_rng(0)
    f = PressureFilter(force_accel_std=2.0, force_std=0.1)
    errs_raw, errs_filt = [], []
    for k in range(120):
        noisy = 2.0 + rng.normal(0, 0.1)
        img = blob_image([(50, 60), (90, 60)], [noisy / 2, noisy / 2], timestamp=k / 30)
        s = f.update(img)
        if k > 30:
            errs_raw.append(abs(s.raw_force - 2.0))
            errs_filt.append(abs(s.force - 2.0))
    assert s.contact
    assert abs(s.force - 2.0) < 0.1
    assert np.mean(errs_filt) < 0.6 * np.mean(errs_raw)


def test_ramp_rate_estimated_with_jittered_dt() -> None:
    rng = np.random.default_rng(1)
    f = PressureFilter()
    t = 0.0
    for _ in range(90):
        t += 1 / 30 + rng.uniform(-0.01, 0.01)
        force = 0.5 + 3.0 * t
        s = f.update(blob_image([(50, 60), (90, 60)], [force / 2] * 2, timestamp=t))
    assert abs(s.force_rate - 3.0) < 0.3
    assert abs(s.force - (0.5 + 3.0 * t)) < 0.1
    assert 25 < f.stats.rate_hz < 36


def test_dropped_frame_predicts_only() -> None:
    f = PressureFilter()
    for k in range(60):
        s = f.update(blob_image([(50, 60)], [1.0 + 3.0 * k / 30], timestamp=k / 30))
    before = s.force
    d = f.update(None, timestamp=60 / 30)
    assert math.isnan(d.raw_force)
    assert d.force == pytest.approx(before + 3.0 / 30, abs=0.05)
    assert d.frame_age == pytest.approx(1 / 30)
    assert f.stats.dropped == 1
    with pytest.raises(InvalidInputError, match="timestamp"):
        f.update(None)


def test_contact_hysteresis() -> None:
    f = PressureFilter(contact_on=0.3, contact_off=0.1, force_accel_std=500.0)
    seq = [0.0, 0.2, 0.4, 0.25, 0.15, 0.05, 0.2]
    out = []
    for k, force in enumerate(seq * 1):
        for j in range(10):
            s = f.update(blob_image([(50, 60)], [force], timestamp=(10 * k + j) / 30))
        out.append(s.contact)
    assert out == [False, False, True, True, True, False, False]


def test_two_tracks_keep_identity_when_one_disappears_and_returns() -> None:
    f = PressureFilter()
    t = 0.0
    for k in range(30):
        t = k / 30
        s = f.update(blob_image([(40 + k, 60), (100 + k, 62)], [1.0, 1.0], timestamp=t))
    assert s.left is not None and s.right is not None
    assert s.left.position[0] < s.right.position[0]
    assert s.left.velocity[0] == pytest.approx(30.0, abs=5.0)
    s = f.update(blob_image([(100 + 30, 62)], [1.0], timestamp=31 / 30))
    assert s.right is not None and s.right.position[0] > 120
    assert s.left is not None and s.left.missed == 1
    for k in range(32, 36):
        s = f.update(blob_image([(40 + k, 60), (100 + k, 62)], [1.0, 1.0], timestamp=k / 30))
    assert s.left is not None and s.left.position[0] == pytest.approx(75, abs=2)
    assert s.right is not None and s.right.position[0] == pytest.approx(135, abs=2)
    assert s.fingertip_mean == pytest.approx((105, 61), abs=2)


def test_gating_rejects_a_far_jump_and_track_times_out() -> None:
    f = PressureFilter(track_timeout=0.2, partner_timeout=0.0)
    for k in range(20):
        s = f.update(blob_image([(40, 60), (100, 60)], [1.0, 1.0], timestamp=k / 30))
    s = f.update(blob_image([(40, 60), (100, 110)], [1.0, 1.0], timestamp=20 / 30))
    assert s.right is not None and s.right.position[1] == pytest.approx(60, abs=2)
    assert f.stats.rejected_peaks == 1
    for k in range(21, 30):
        s = f.update(blob_image([(40, 60)], [1.0], timestamp=k / 30))
    assert s.left is not None and s.right is None


def test_single_tip_then_second_tip_is_ordered_left_right() -> None:
    f = PressureFilter()
    for k in range(5):
        s = f.update(blob_image([(100, 60)], [1.0], timestamp=k / 30))
    assert s.left is not None and s.right is None
    for k in range(5, 10):
        s = f.update(blob_image([(100, 60), (40, 60)], [1.0, 1.0], timestamp=k / 30))
    assert s.left is not None and s.right is not None
    assert s.left.position[0] == pytest.approx(40, abs=1)
    assert s.right.position[0] == pytest.approx(100, abs=1)


def test_cop_and_peak_max() -> None:
    f = PressureFilter()
    s = f.update(blob_image([(40, 60), (100, 60)], [1.0, 3.0], timestamp=0.0))
    assert s.cop is not None and s.cop[0] == pytest.approx(85, abs=1)
    assert s.peak_max == pytest.approx((100, 60), abs=1)
    s0 = PressureFilter().update(blob_image([], [], timestamp=0.0))
    assert s0.cop is None and s0.peak_max is None and not s0.contact


def test_bad_config_and_backwards_time() -> None:
    with pytest.raises(InvalidInputError, match="contact_off"):
        FilterConfig(contact_on=0.1, contact_off=0.2)
    with pytest.raises(InvalidInputError, match="unknown filter option"):
        PressureFilter(bogus=1.0)
    f = PressureFilter()
    f.update(blob_image([], [], timestamp=1.0))
    with pytest.raises(InvalidInputError, match="backwards"):
        f.update(blob_image([], [], timestamp=0.5))
    f.reset()
    assert f.update(blob_image([], [], timestamp=0.5)).timestamp == 0.5


def test_latency_is_update_time_minus_frame_time() -> None:
    f = PressureFilter()
    f.update(blob_image([(50, 60)], [1.0], timestamp=1.0), timestamp=1.08)
    assert f.stats.latency_s == pytest.approx(0.08)


def test_a_lifted_tip_rides_along_with_its_partner() -> None:
    f = PressureFilter(track_timeout=0.2, partner_timeout=1.0)
    for k in range(20):
        s = f.update(blob_image([(40 + k, 60), (100 + k, 60)], [1.0, 1.0], timestamp=k / 30))
    for k in range(20, 40):
        s = f.update(blob_image([(40 + k, 60)], [2.0], timestamp=k / 30))
    assert s.right is not None and s.right.missed == 20
    assert s.right.position[0] == pytest.approx(40 + 39 + 60, abs=2)
    assert s.fingertip_mean == pytest.approx((40 + 39 + 30, 60), abs=2)
    for k in range(40, 80):
        s = f.update(blob_image([(40 + k, 60)], [2.0], timestamp=k / 30))
    assert s.right is None


def test_reported_uncertainty_sets_the_measurement_noise() -> None:
    rng = np.random.default_rng(3)
    quiet, trusting = PressureFilter(force_gate=50.0), PressureFilter(force_gate=50.0)
    swing_quiet, swing_trusting = [], []
    for k in range(150):
        noisy = 2.0 + rng.normal(0, 0.5)
        img = blob_image([(50, 60), (90, 60)], [noisy / 2] * 2, timestamp=k / 12)
        told = dataclasses.replace(img, force_std=0.5)
        a, b = quiet.update(told), trusting.update(img)
        if k > 30:
            swing_quiet.append(a.force)
            swing_trusting.append(b.force)
    assert np.std(swing_quiet) < 0.8 * np.std(swing_trusting)
    assert abs(np.mean(swing_quiet) - 2.0) < 0.15


def test_innovation_gate_skips_a_lone_spike_but_follows_a_step() -> None:
    f = PressureFilter()
    for k in range(30):
        s = f.update(blob_image([(50, 60), (90, 60)], [1.0, 1.0], timestamp=k / 12))
    spike = f.update(blob_image([(50, 60), (90, 60)], [4.0, 4.0], timestamp=30 / 12))
    assert spike.force == pytest.approx(2.0, abs=0.1)
    assert f.stats.rejected_forces == 1
    assert f.stats.force_innovation > f.config.force_gate
    s = f.update(blob_image([(50, 60), (90, 60)], [1.0, 1.0], timestamp=31 / 12))
    assert s.force == pytest.approx(2.0, abs=0.1)
    for k in range(32, 35):
        s = f.update(blob_image([(50, 60), (90, 60)], [3.0, 3.0], timestamp=k / 12))
    assert s.force == pytest.approx(6.0, abs=0.3)
    assert f.stats.rejected_forces == 2
    with pytest.raises(InvalidInputError, match="force_gate_frames"):
        FilterConfig(force_gate_frames=-1)
