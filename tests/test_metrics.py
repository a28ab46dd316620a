"""The paper's metrics on hand-made frames."""

from __future__ import annotations

import numpy as np
import pytest

from vpec_skills.errors import InvalidInputError
from vpec_skills.metrics import PressureMetrics


def test_perfect_prediction() -> None:
    gt = np.zeros((4, 10, 10))
    gt[1, 2:5, 2:5] = 5000.0
    m = PressureMetrics()
    m.update(gt, gt)
    r = m.result()
    assert r["temporal_accuracy"] == 1.0
    assert r["contact_iou"] == 1.0
    assert r["volumetric_iou"] == pytest.approx(1.0)
    assert r["mae_pa"] == 0.0


def test_hand_made_frames_are_dataset_level_sums() -> None:
    m = PressureMetrics(threshold_pa=1000.0)
    gt1 = np.zeros((2, 4))
    gt1[0, :2] = 2000.0
    pr1 = np.zeros((2, 4))
    pr1[0, 1:3] = 1000.0
    m.update(pr1, gt1)
    gt2 = np.zeros((2, 4))
    pr2 = np.zeros((2, 4))
    pr2[1, 3] = 1500.0
    m.update(pr2, gt2)
    r = m.result()
    assert r["temporal_accuracy"] == 0.5
    # frame 1: inter 1 (col 1), union 3; frame 2: inter 0, union 1 -> 1 / 4 over the dataset
    assert r["contact_iou"] == pytest.approx(1 / 4)
    vol_min = 1000.0
    vol_max = 2000 + 2000 + 1000 + 1500
    assert r["volumetric_iou"] == pytest.approx(vol_min / vol_max)
    assert r["mae_pa"] == pytest.approx((1000 + 2000 + 1000 + 1500) / 16)


def test_merge_equals_single_pass() -> None:
    rng = np.random.default_rng(0)
    a = rng.exponential(800, (6, 8, 8))
    b = rng.exponential(800, (6, 8, 8))
    whole = PressureMetrics()
    whole.update(a, b)
    left, right = PressureMetrics(), PressureMetrics()
    left.update(a[:3], b[:3])
    right.update(a[3:], b[3:])
    left.merge(right)
    assert left.result() == pytest.approx(whole.result())


def test_errors() -> None:
    with pytest.raises(InvalidInputError, match="no frames"):
        PressureMetrics().result()
    with pytest.raises(InvalidInputError, match="differs"):
        PressureMetrics().update(np.zeros((2, 2)), np.zeros((3, 2)))
    with pytest.raises(InvalidInputError, match="NaN"):
        PressureMetrics().update(np.full((2, 2), np.nan), np.zeros((2, 2)))


def test_frame_terms_pick_frames_as_whole_frames() -> None:
    """Terms taken per frame from two predictions score as that mixed prediction would."""
    from vpec_skills.metrics import FrameTerms, frame_terms

    rng = np.random.default_rng(1)
    gt = rng.exponential(900, (5, 6, 6))
    pred = rng.exponential(900, (5, 6, 6))
    keep = np.array([True, False, True, False, False])
    mixed = np.where(keep[:, None, None], pred, 0.0)
    direct = PressureMetrics()
    direct.update(mixed, gt)
    picked = PressureMetrics()
    terms = frame_terms(pred, gt)
    picked.add(FrameTerms.concat([terms]).where(keep, frame_terms(np.zeros_like(gt), gt)))
    assert picked.result() == pytest.approx(direct.result())
    assert terms.pred_contact.shape == (5,) and terms.pixels.tolist() == [36] * 5
    with pytest.raises(InvalidInputError, match="keep has shape"):
        terms.where(keep[:3], terms)
    with pytest.raises(InvalidInputError, match="no frame terms"):
        FrameTerms.concat([])
