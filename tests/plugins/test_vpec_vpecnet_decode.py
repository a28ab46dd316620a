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
    frame_confidence,
    resolve,
    resolve_gate,
    resolve_magnitude,
    resolve_tta,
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


def test_frame_gate_empties_frames_with_no_sure_pixel() -> None:
    """Frame 0 holds one pixel 97 % sure: all its pixels over the pixel threshold stay. Frame 1's
    surest pixel is 80 % sure: it reads empty under a 0.9 gate, and as before without one."""
    values = torch.as_tensor(class_values("tendon"), dtype=torch.float32)
    sure, unsure = _row(0.03, 4, 0.9), _row(0.2, 4, 0.7)
    lg = torch.cat([_logits([sure, unsure, _row(0.99, 4, 0.005)]),
                    _logits([unsure, unsure, _row(0.99, 4, 0.005)])])
    ungated = decode_pressure(lg, values, 0.5)
    gated = decode_pressure(lg, values, 0.5, gate=0.9)
    assert torch.equal(gated[0], ungated[0]) and (gated[0, 0, :2] > 0).all()
    assert (ungated[1, 0, :2] > 0).all() and not gated[1].any()
    assert frame_confidence(lg).tolist() == pytest.approx([0.97, 0.8], abs=1e-4)


def test_resolve_gate_options_and_checkpoint() -> None:
    tuned = {"decode": {"contact_probability": 0.8, "frame_probability": 0.97}}
    assert resolve_gate("auto", tuned) == pytest.approx(0.97)
    assert resolve_gate(None, {"decode": {"contact_probability": 0.8}}) is None
    assert resolve_gate("none", tuned) is None
    assert resolve_gate("0.99", tuned) == pytest.approx(0.99) and resolve_gate(0.9) == 0.9
    assert describe(0.8, "geometric", 0.97) == \
        "P(contact) >= 0.8, geometric magnitude, frame gate 0.97"
    for bad in ("often", 1.5, 0.0):
        with pytest.raises(InvalidInputError, match=r"frame gate|contact probability"):
            resolve_gate(bad)


def test_tuning_gates_out_unsure_phantom_frames() -> None:
    """Pressed frames hold one sure pixel among 70 %-sure ones; empty frames hold a few 70 %-sure
    pixels (a tip hovering). No pixel threshold can tell them apart; the frame gate can."""
    values = torch.as_tensor(class_values("tendon"), dtype=torch.float32)
    sure, unsure, air = _row(0.02, 4, 0.95), _row(0.3, 4, 0.6), _row(0.99, 4, 0.005)
    batches = []
    for k in range(6):
        if k % 2:
            truth = np.where(np.arange(8) < 4, values[4].item(), 0.0)[None, None, :]
            rows = [sure, unsure, unsure, unsure] + [air] * 4
        else:
            truth = np.zeros((1, 1, 8))
            rows = [unsure, unsure] + [air] * 6
        batches.append((_logits(rows), truth))
    res = tune_contact_probability(iter(batches), values)
    assert res["frame_probability"] is not None and res["frame_probability"] > 0.7
    assert res["contact_probability"] is None or res["contact_probability"] <= 0.7
    assert res["metrics"]["temporal_accuracy"] == 1.0
    assert res["metrics"]["contact_iou"] == pytest.approx(1.0)
    ungated = [v for k, v in res["scan"].items() if "frame gate" not in k]
    assert all(v["temporal_accuracy"] < 1.0 or v["contact_iou"] < 0.5 for v in ungated)


def test_tuned_gate_scores_as_decode_pressure_does() -> None:
    """The tuning's per-frame shortcut gives the metrics a full decode with the gate gives."""
    from vpec_skills.metrics import PressureMetrics

    values = torch.as_tensor(class_values("pneumatic"), dtype=torch.float32)
    gen = torch.Generator().manual_seed(3)
    lg = torch.randn(6, 9, 4, 5, generator=gen)
    lg[:, 0] += torch.tensor([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])[:, None, None]
    conf = frame_confidence(lg)
    assert (conf < 0.9).any() and ((conf >= 0.9) & (conf < 0.99)).any() and (conf >= 0.99).any(), \
        f"the frames must straddle both gates, got {conf.tolist()}"
    truth = np.where(np.random.default_rng(3).random((6, 4, 5)) < 0.3, 5000.0, 0.0)
    res = tune_contact_probability(iter([(lg, truth)]), values, candidates=(0.6,),
                                   gates=(0.9, 0.99))
    for gate in (None, 0.9, 0.99):
        m = PressureMetrics()
        m.update(decode_pressure(lg, values, 0.6, "geometric", gate).numpy(), truth)
        assert res["scan"][describe(0.6, "geometric", gate)] == pytest.approx(m.result())


def test_resolve_tta_reads_the_checkpoint_and_refuses_unknown_ones() -> None:
    assert resolve_tta("auto") is False and resolve_tta(None, {}) is False
    ck = {"decode": {"contact_probability": 0.9, "tta": "flip"}}
    assert resolve_tta("auto", ck) is True and resolve_tta("none", ck) is False
    assert resolve_tta("flip") is True
    with pytest.raises(InvalidInputError, match="tta must be 'auto', 'none' or 'flip'"):
        resolve_tta("mirror")
    assert describe(0.9, "geometric", 0.97, flip=True) == \
        "P(contact) >= 0.9, geometric magnitude, frame gate 0.97, flip-averaged"
