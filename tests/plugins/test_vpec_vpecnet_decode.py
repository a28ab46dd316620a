"""Decoding logits: VPEC's argmax, the contact threshold, the magnitude rules, resolving
options, tuning them."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from vpec_vpecnet.decode import (
    decode_classes,
    decode_pressure,
    describe,
    resolve,
    resolve_magnitude,
    tune_contact_probability,
)

from vpec_skills.errors import InvalidInputError
from vpec_skills.pressure import class_values


def _logits(probs: list[list[float]]) -> torch.Tensor:
    """(1, 9, 1, P) logits whose softmax is each row of ``probs`` (one pixel per row)."""
    p = torch.tensor(probs, dtype=torch.float32).clamp_min(1e-6)
    return p.log().T[None, :, None, :]


def _row(p0: float, k: int, pk: float) -> list[float]:
    rest = (1.0 - p0 - pk) / 7.0
    return [p0 if i == 0 else pk if i == k else rest for i in range(9)]


def test_argmax_is_vpecs_rule() -> None:
    lg = torch.randn(2, 9, 5, 7)
    assert torch.equal(decode_classes(lg, None), lg.argmax(dim=1))


def test_threshold_weighs_any_pressure_against_none() -> None:
    # p0 = 0.4 beats every single pressure class, yet 60 % of the mass says "pressed"
    unsure = _row(0.4, 5, 0.25)
    sure = _row(0.02, 3, 0.9)
    lg = _logits([unsure, sure])
    assert decode_classes(lg, None)[0, 0].tolist() == [0, 3]
    assert decode_classes(lg, 0.5)[0, 0].tolist() == [5, 3]
    assert decode_classes(lg, 0.7)[0, 0].tolist() == [0, 3]
    assert decode_classes(lg, 0.99)[0, 0].tolist() == [0, 0]


def test_resolve_options_and_checkpoint() -> None:
    tuned = {"decode": {"contact_probability": 0.93}}
    assert resolve("auto", tuned) == pytest.approx(0.93)
    assert resolve(None, tuned) == pytest.approx(0.93)
    assert resolve("auto", {}) is None and resolve("auto", None) is None
    assert resolve("argmax", tuned) is None
    assert resolve("0.8", tuned) == pytest.approx(0.8) and resolve(0.6) == pytest.approx(0.6)
    assert describe(None) == "argmax" and describe(0.9) == "P(contact) >= 0.9"


@pytest.mark.parametrize("bad", ["maybe", "1.5", 0.0, 1.0, -0.2, math.nan])
def test_bad_decode_is_refused_by_name(bad: object) -> None:
    with pytest.raises(InvalidInputError, match=r"contact probability|decode must"):
        resolve(bad)  # type: ignore[arg-type]


def test_bad_tuned_value_in_a_checkpoint_is_refused() -> None:
    with pytest.raises(InvalidInputError, match="between 0 and 1"):
        resolve("auto", {"decode": {"contact_probability": 2.0}})


def test_tuning_removes_unsure_false_contact() -> None:
    """Pressed pixels are sure; empty ones lean to pressure (as a nonzero-weighted model's
    do): the tuned threshold must drop them, find every pressed pixel and beat the argmax's
    mean score."""
    values = torch.as_tensor(class_values("tendon"), dtype=torch.float32)
    rng = np.random.default_rng(0)
    batches = []
    for _ in range(4):
        pressed = rng.random(64) < 0.3
        truth = np.where(pressed, values[4].item(), 0.0)[None, None, :]
        rows = [_row(0.03, 4, 0.92) if p else _row(0.3, 4, 0.6) for p in pressed]
        batches.append((_logits(rows), truth))
    res = tune_contact_probability(iter(batches), values)
    assert res["contact_probability"] is not None
    assert 0.7 <= res["contact_probability"] <= 0.95
    argmax = res["scan"]["argmax"]
    assert res["metrics"]["contact_iou"] == pytest.approx(1.0)
    assert argmax["contact_iou"] < 0.5
    assert res["score"] > (argmax["temporal_accuracy"] + argmax["contact_iou"]
                           + argmax["volumetric_iou"]) / 3


def test_tuning_keeps_the_argmax_when_it_is_best() -> None:
    values = torch.as_tensor(class_values("tendon"), dtype=torch.float32)
    truth = np.where(np.arange(16) < 8, values[2].item(), 0.0)[None, None, :]
    rows = [_row(0.45, 2, 0.5) if i < 8 else _row(0.99, 2, 0.005) for i in range(16)]
    res = tune_contact_probability(iter([(_logits(rows), truth)]), values)
    # pressed pixels are 55 % sure: the argmax finds them, every threshold above 0.55 loses
    # them, 0.5 only ties, so the argmax is kept
    assert res["contact_probability"] is None
    assert res["metrics"]["contact_iou"] == pytest.approx(1.0)
    assert res["scan"]["P(contact) >= 0.6"]["contact_iou"] == 0.0


def test_class_magnitude_is_the_likeliest_class_pressure() -> None:
    values = torch.as_tensor(class_values("tendon"), dtype=torch.float32)
    lg = torch.randn(2, 9, 5, 7)
    for rule in (None, 0.6):
        assert torch.equal(decode_pressure(lg, values, rule, "class"),
                           values[decode_classes(lg, rule)])


def test_geometric_magnitude_reads_the_middle_of_what_the_model_believes() -> None:
    """Half 3 kPa, half 12 kPa reads 6 kPa (the class reads one of the two); the same pixels
    are pressed under both rules."""
    values = torch.as_tensor(class_values("tendon"), dtype=torch.float32)
    split = [0.02, 0, 0, 0.49, 0, 0.49, 0, 0, 0]
    lg = _logits([split, _row(0.95, 4, 0.04)])
    geo = decode_pressure(lg, values, 0.5, "geometric")[0, 0]
    assert geo[0].item() == pytest.approx(6000.0, rel=1e-3)
    assert decode_pressure(lg, values, 0.5, "class")[0, 0, 0].item() in (3000.0, 12000.0)
    assert geo[1].item() == 0.0
    with pytest.raises(InvalidInputError, match="magnitude"):
        decode_pressure(lg, values, 0.5, "median")


def test_resolve_magnitude_options_and_checkpoint() -> None:
    assert resolve_magnitude("auto", {"decode": {"magnitude": "geometric"}}) == "geometric"
    assert resolve_magnitude(None, {"decode": {"contact_probability": 0.9}}) == "class"
    assert resolve_magnitude("class", {"decode": {"magnitude": "geometric"}}) == "class"
    assert describe(0.9, "geometric") == "P(contact) >= 0.9, geometric magnitude"
    with pytest.raises(InvalidInputError, match="magnitude must be"):
        resolve_magnitude("loud")
    with pytest.raises(InvalidInputError, match="magnitude must be"):
        resolve_magnitude("auto", {"decode": {"magnitude": "loud"}})


def test_tuning_picks_the_geometric_magnitude_when_it_fits_better() -> None:
    """Every pressed pixel is 6 kPa and the model splits it between 3 and 12 kPa."""
    values = torch.as_tensor(class_values("tendon"), dtype=torch.float32)
    split = [0.02, 0, 0, 0.49, 0, 0.49, 0, 0, 0]
    truth = np.where(np.arange(16) < 8, 6000.0, 0.0)[None, None, :]
    rows = [split if i < 8 else _row(0.99, 2, 0.005) for i in range(16)]
    res = tune_contact_probability(iter([(_logits(rows), truth)]), values)
    assert res["magnitude"] == "geometric"
    assert res["metrics"]["volumetric_iou"] == pytest.approx(1.0, abs=1e-3)
    assert res["scan"]["argmax"]["volumetric_iou"] < 0.75


def test_tuning_decodes_every_rule_as_decode_pressure_does() -> None:
    from vpec_vpecnet.decode import CANDIDATES, MAGNITUDES, _decode_all

    values = torch.as_tensor(class_values("pneumatic"), dtype=torch.float32)
    lg = torch.randn(2, 9, 6, 5) * 3
    rules = [(r, mg) for mg in MAGNITUDES for r in [None, *CANDIDATES]]
    for (r, mg), p in _decode_all(lg, values, rules):
        assert torch.allclose(p, decode_pressure(lg, values, r, mg), rtol=1e-5)
