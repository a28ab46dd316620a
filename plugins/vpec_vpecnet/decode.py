"""From VPEC-Net's 9-class logits to per-pixel classes: VPEC's argmax, or a contact threshold.

The argmax calls a pixel pressed whenever one pressure class beats "no contact", however
little the network is sure of it; a model trained with the nonzero classes weighted up (as the
bundled ones are) then sees contact where there is none. The threshold rule separates the two
questions: a pixel is pressed when the probability of *any* pressure class reaches
``contact_probability``, and then takes its most likely pressure class. The threshold is chosen
on held-out frames (:func:`tune_contact_probability`) and stored in the checkpoint, so the
estimator and ``vpec evaluate`` decode the way the model was tuned.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import torch

from vpec_skills.errors import InvalidInputError
from vpec_skills.metrics import PressureMetrics

ARGMAX = "argmax"
"""VPEC's decoding: the most likely of the 9 classes."""
AUTO = "auto"
"""The checkpoint's tuned contact probability when it has one, else the argmax."""
DECODE_KEY = "decode"
"""Checkpoint key holding ``{"contact_probability": p, ...}``."""
CANDIDATES = (0.5, 0.6, 0.7, 0.75, 0.8, 0.85, 0.9, 0.93, 0.95, 0.97, 0.98, 0.99)
"""Contact probabilities :func:`tune_contact_probability` tries."""

Decode = float | None
"""A resolved rule: a contact probability in (0, 1), or None for the argmax."""


def check_probability(p: float) -> float:
    """``p`` as a float strictly inside (0, 1), or InvalidInputError naming it."""
    try:
        v = float(p)
    except (TypeError, ValueError):
        raise InvalidInputError(f"contact probability must be a number, got {p!r}") from None
    if not 0.0 < v < 1.0:
        raise InvalidInputError(f"contact probability must lie strictly between 0 and 1, got {v}")
    return v


def resolve(decode: str | float | None, checkpoint: dict[str, Any] | None = None) -> Decode:
    """A decode option ("auto", "argmax", a probability, or its text) as a rule.

    "auto" (and None) take the checkpoint's tuned contact probability, or the argmax when the
    checkpoint has none.
    """
    if decode is None or decode == AUTO:
        tuned = (checkpoint or {}).get(DECODE_KEY) or {}
        p = tuned.get("contact_probability")
        return None if p is None else check_probability(p)
    if decode == ARGMAX:
        return None
    if isinstance(decode, str):
        try:
            return check_probability(float(decode))
        except ValueError:
            raise InvalidInputError(
                f"decode must be '{AUTO}', '{ARGMAX}' or a contact probability, got {decode!r}"
            ) from None
    return check_probability(decode)


def describe(rule: Decode) -> str:
    """A short human name of a rule, for tables and logs."""
    return ARGMAX if rule is None else f"P(contact) >= {rule:g}"


def decode_classes(logits: torch.Tensor, rule: Decode = None) -> torch.Tensor:
    """Per-pixel classes (N, H, W) from logits (N, 9, H, W) under ``rule``."""
    if rule is None:
        return logits.argmax(dim=1)
    prob = logits.softmax(dim=1)
    pressed = (1.0 - prob[:, 0]) >= rule
    return torch.where(pressed, prob[:, 1:].argmax(dim=1) + 1, 0)


def tune_contact_probability(
    batches: Iterable[tuple[torch.Tensor, np.ndarray]],
    values: torch.Tensor,
    candidates: Sequence[float] = CANDIDATES,
) -> dict[str, Any]:
    """The rule that maximises the mean of the three Table I metrics on held-out frames.

    Args:
        batches: (logits at the truth's resolution, true pressure in Pa) pairs, one pass.
        values: the gripper's class pressures (Pa), indexed by class.
        candidates: contact probabilities to try beside the argmax.

    Returns:
        ``contact_probability`` (None when the argmax wins), ``score`` and ``metrics`` of the
        chosen rule, and ``scan``: every rule's metrics, keyed by :func:`describe`.
    """
    rules: list[Decode] = [None, *(check_probability(c) for c in candidates)]
    acc = {r: PressureMetrics() for r in rules}
    for logits, truth in batches:
        for r in rules:
            acc[r].update(values[decode_classes(logits, r)].cpu().numpy(), truth)
    scan = {describe(r): m.result() for r, m in acc.items()}

    def score(r: Decode) -> float:
        m = scan[describe(r)]
        return (m["temporal_accuracy"] + m["contact_iou"] + m["volumetric_iou"]) / 3.0

    best = max(rules, key=score)
    return {"contact_probability": best, "score": score(best),
            "metrics": scan[describe(best)], "scan": scan}
