"""The NumPy decode on the estimator's hot path gives torch's decode_pressure to float rounding."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from vpec_vpecnet.decode import CLASS, GEOMETRIC, decode_pressure
from vpec_vpecnet.fastdecode import decode_batch, decode_frame, first_argmax

from vpec_skills.errors import InvalidInputError
from vpec_skills.pressure import class_values

RULES = [(None, CLASS, None), (0.8, CLASS, None), (None, GEOMETRIC, None),
         (0.8, GEOMETRIC, None), (None, GEOMETRIC, 0.9), (0.5, CLASS, 0.97)]


def _logits(seed: int, scale: float = 6.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((2, 9, 48, 60)).astype(np.float32) * scale
    x[:, 0] += 4.0
    return x


@pytest.mark.parametrize(("rule", "magnitude", "gate"), RULES)
@pytest.mark.parametrize("gripper", ["tendon", "pneumatic"])
def test_matches_torch(rule: float | None, magnitude: str, gate: float | None,
                       gripper: str) -> None:
    logits = _logits(1)
    values = class_values(gripper)
    ref = decode_pressure(torch.from_numpy(logits), torch.as_tensor(values, dtype=torch.float32),
                          rule, magnitude, gate).numpy()
    got = decode_batch(logits, values, rule, magnitude, gate)
    assert got.shape == ref.shape and got.dtype == np.float32
    assert np.array_equal(got > 0, ref > 0), "the same pixels pressed"
    if magnitude == CLASS:
        assert np.array_equal(got, ref)
    else:
        np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-6)
    assert 0 < (ref > 0).mean() < 1, "the logits press some pixels and not others"


def test_the_frame_gate_empties_an_unsure_frame() -> None:
    logits = np.zeros((9, 8, 8), np.float32)
    logits[0] = 1.0
    logits[3] = 1.5
    values = class_values("tendon")
    assert decode_frame(logits, values, None, CLASS, None).max() == values[3]
    assert decode_frame(logits, values, None, CLASS, 0.9).max() == 0.0


def test_extreme_logits_stay_finite() -> None:
    logits = np.full((9, 4, 4), -80.0, np.float32)
    logits[0, :2] = 90.0
    logits[5, 2:] = 90.0
    out = decode_frame(logits, class_values("tendon"), 0.5, GEOMETRIC, None)
    assert np.isfinite(out).all()
    assert (out[:2] == 0).all() and (out[2:] > 0).all()


def test_refuses_an_unknown_magnitude() -> None:
    with pytest.raises(InvalidInputError, match="magnitude"):
        decode_frame(np.zeros((9, 2, 2), np.float32), class_values("tendon"), None, "loud")


def test_first_argmax_breaks_ties_as_numpy_does() -> None:
    planes = np.random.default_rng(3).integers(0, 3, (9, 16, 16)).astype(np.float32)
    assert np.array_equal(first_argmax(planes, planes.max(axis=0)), planes.argmax(axis=0))


@pytest.mark.parametrize(("rule", "magnitude", "gate"), RULES)
def test_pixels_at_the_candidate_bound_decode_as_torch_does(
    rule: float | None, magnitude: str, gate: float | None
) -> None:
    """Eight nearly equal pressure logits weigh nearly the most a lead can: pixels around the
    bound that decides which pixels are decoded must come out as the dense decode has them."""
    rng = np.random.default_rng(7)
    bounds = [np.log(p / (1 - p)) - np.log(8.0) for p in (rule, gate) if p is not None]
    leads = np.concatenate([b + np.linspace(-0.6, 0.6, 49) for b in [0.0, *bounds]])
    logits = np.zeros((9, 1, len(leads)), np.float32)
    logits[1:, 0] = leads.astype(np.float32)
    logits[1:, 0] -= (0.01 * rng.permutation(8)).astype(np.float32)[:, None]
    logits[:, 0, :3] = rng.standard_normal((9, 3)).astype(np.float32) * 8
    values = class_values("tendon")
    ref = decode_pressure(torch.from_numpy(logits[None]),
                          torch.as_tensor(values, dtype=torch.float32),
                          rule, magnitude, gate).numpy()[0]
    got = decode_frame(logits, values, rule, magnitude, gate)
    assert np.array_equal(got > 0, ref > 0)
    np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-6)


def test_a_frame_with_nothing_near_contact_decodes_to_zeros_without_work() -> None:
    logits = np.full((9, 64, 80), -5.0, np.float32)
    logits[0] = 10.0
    for rule, magnitude, gate in RULES:
        assert not decode_frame(logits, class_values("pneumatic"), rule, magnitude, gate).any()
