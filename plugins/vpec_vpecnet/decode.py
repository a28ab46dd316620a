"""From VPEC-Net's 9-class logits to per-pixel classes: VPEC's argmax, or a contact threshold.

The argmax calls a pixel pressed whenever one pressure class beats "no contact", however
little the network is sure of it; a model trained with the nonzero classes weighted up (as the
bundled ones are) then sees contact where there is none. The threshold rule separates the two
questions: a pixel is pressed when the probability of *any* pressure class reaches
``contact_probability``, and then takes its most likely pressure class. The threshold is chosen
on held-out frames (:func:`tune_contact_probability`) and stored in the checkpoint, so the
estimator and ``vpec evaluate`` decode the way the model was tuned.

A pressed pixel's *magnitude* is read one of two ways: ``class`` (VPEC: the pressure of its
most likely class) or ``geometric`` (the probability-weighted geometric mean of the pressure
classes' pressures). The classes are log-spaced (each twice the last), so a model unsure
between neighbouring classes, or one that has learned where contact is better than how hard,
reads the middle of what it believes rather than its commonest class. The tuning picks the
magnitude rule too.

A third, optional rule decides per *frame*: the frame gate calls a whole frame empty unless
some pixel's contact probability reaches ``frame_probability`` (above the pixel threshold).
Each pixel of a real contact need only clear the pixel threshold, but the contact as a whole
must hold one pixel the network is sure of, so a frame whose every pressed pixel is only just
over the threshold (often a fingertip hovering a few millimetres up) reads empty.
VPEC's temporal accuracy counts a frame as in contact when any one pixel is, so a single
unsure pixel costs a whole frame there. The tuning tries the gate with every pixel rule.

Test-time augmentation (``tta``) is not tuned but chosen: ``flip`` averages the logits of
each crop with those of its left-right mirror (mirrored back), twice the network's work; the
models train on mirrored crops, so the two views are two honest guesses whose mean is
steadier on the faint contacts a single view reads one way or the other. ``--tune-decode``
tunes the rules above under the augmentation it is run with and stores it beside them.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from typing import Any

import numpy as np
import torch

from vpec_skills.errors import InvalidInputError
from vpec_skills.metrics import FrameTerms, PressureMetrics, frame_terms

ARGMAX = "argmax"
"""VPEC's decoding: the most likely of the 9 classes."""
AUTO = "auto"
"""The checkpoint's tuned contact probability when it has one, else the argmax."""
DECODE_KEY = "decode"
"""Checkpoint key holding ``{"contact_probability": p, ...}``."""
CANDIDATES = (0.5, 0.6, 0.7, 0.75, 0.8, 0.85, 0.9, 0.93, 0.95, 0.97, 0.98, 0.99)
"""Contact probabilities :func:`tune_contact_probability` tries."""
FRAME_CANDIDATES = (0.9, 0.95, 0.97, 0.98, 0.99, 0.995, 0.999)
"""Frame-gate probabilities :func:`tune_contact_probability` tries (each above the pixel
threshold it goes with)."""
NO_GATE = "none"
"""The frame-gate option that turns the gate off whatever the checkpoint says."""

TTA_NONE, TTA_FLIP = "none", "flip"
TTAS = (TTA_NONE, TTA_FLIP)
"""Test-time augmentations: none, or the average with the left-right mirror."""

Decode = float | None
"""A resolved rule: a contact probability in (0, 1), or None for the argmax."""

CLASS, GEOMETRIC = "class", "geometric"
MAGNITUDES = (CLASS, GEOMETRIC)
"""How a pressed pixel's pressure is read: its likeliest class's, or the probability-weighted
geometric mean over the pressure classes."""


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
    return _resolve_probability(decode, checkpoint, "contact_probability", ARGMAX, "decode")


def resolve_magnitude(magnitude: str | None, checkpoint: dict[str, Any] | None = None) -> str:
    """A magnitude option ("auto", "class", "geometric") as a rule; "auto" (and None) take the
    checkpoint's tuned one, else "class" (VPEC's)."""
    return _resolve_choice(magnitude, checkpoint, "magnitude", MAGNITUDES)


def resolve_gate(gate: str | float | None, checkpoint: dict[str, Any] | None = None) -> Decode:
    """A frame-gate option ("auto", "none", a probability, or its text) as a probability, or
    None for no gate; "auto" (and None) take the checkpoint's tuned gate, else none."""
    return _resolve_probability(gate, checkpoint, "frame_probability", NO_GATE, "frame gate")


def _resolve_probability(
    option: str | float | None, checkpoint: dict[str, Any] | None, key: str, off: str, what: str
) -> Decode:
    """``option`` as a probability or None: "auto"/None read ``key`` from the checkpoint's tuned
    decoding, ``off`` is None, anything else must be a probability (or its text)."""
    if option is None or option == AUTO:
        value = _tuned(checkpoint).get(key)
        return None if value is None else check_probability(value)
    if option == off:
        return None
    if isinstance(option, str):
        try:
            return check_probability(float(option))
        except ValueError:
            raise InvalidInputError(
                f"{what} must be '{AUTO}', '{off}' or a contact probability, got {option!r}"
            ) from None
    return check_probability(option)


def resolve_tta(tta: str | None, checkpoint: dict[str, Any] | None = None) -> bool:
    """A test-time augmentation option ("auto", "none", "flip") as whether to flip-average;
    "auto" (and None) take the one the checkpoint was tuned with, else none."""
    return _resolve_choice(tta, checkpoint, "tta", TTAS) == TTA_FLIP


def _tuned(checkpoint: dict[str, Any] | None) -> dict[str, Any]:
    """The checkpoint's tuned decoding (``{}`` when it has none)."""
    tuned: dict[str, Any] = (checkpoint or {}).get(DECODE_KEY) or {}
    return tuned


def _resolve_choice(
    option: str | None, checkpoint: dict[str, Any] | None, key: str, choices: tuple[str, ...]
) -> str:
    """``option`` if it is one of ``choices``; "auto"/None read ``key`` from the checkpoint's
    tuned decoding, else the first choice (the untuned default)."""
    if option is None or option == AUTO:
        option = _tuned(checkpoint).get(key, choices[0])
    if option not in choices:
        *head, last = (AUTO, *choices)
        named = ", ".join(f"'{c}'" for c in head)
        raise InvalidInputError(f"{key} must be {named} or '{last}', got {option!r}")
    return str(option)


def describe(rule: Decode, magnitude: str = CLASS, gate: Decode = None, flip: bool = False) -> str:
    """A short human name of a rule, for tables and logs."""
    name = ARGMAX if rule is None else f"P(contact) >= {rule:g}"
    if magnitude != CLASS:
        name = f"{name}, {magnitude} magnitude"
    if gate is not None:
        name = f"{name}, frame gate {gate:g}"
    return f"{name}, flip-averaged" if flip else name


def frame_confidence(logits: torch.Tensor) -> torch.Tensor:
    """Each frame's largest pixel contact probability, (N,) from logits (N, 9, H, W)."""
    return _confidence(logits.softmax(dim=1))


def _confidence(prob: torch.Tensor) -> torch.Tensor:
    return (1.0 - prob[:, 0]).flatten(1).amax(dim=1)


def apply_gate(pressure: torch.Tensor, confidence: torch.Tensor, gate: Decode) -> torch.Tensor:
    """``pressure`` (N, H, W) with the frames whose ``confidence`` is below ``gate`` zeroed."""
    if gate is None:
        return pressure
    keep = (confidence >= gate).to(pressure.dtype)[:, None, None]
    return pressure * keep


def decode_classes(logits: torch.Tensor, rule: Decode = None) -> torch.Tensor:
    """Per-pixel classes (N, H, W) from logits (N, 9, H, W) under ``rule``."""
    if rule is None:
        return logits.argmax(dim=1)
    prob = logits.softmax(dim=1)
    return _threshold(prob, _likeliest_pressure(prob), rule)


def _likeliest_pressure(prob: torch.Tensor) -> torch.Tensor:
    """Each pixel's likeliest pressure class (1-8), whatever its contact probability."""
    return prob[:, 1:].argmax(dim=1) + 1


def _threshold(prob: torch.Tensor, likeliest: torch.Tensor, rule: float) -> torch.Tensor:
    return torch.where((1.0 - prob[:, 0]) >= rule, likeliest, 0)


def decode_pressure(
    logits: torch.Tensor, values: torch.Tensor, rule: Decode = None, magnitude: str = CLASS,
    gate: Decode = None,
) -> torch.Tensor:
    """Per-pixel pressure (N, H, W), in the units of ``values``, from logits (N, 9, H, W).

    Args:
        logits: the network's output.
        values: the gripper's class pressures, indexed by class (entry 0 is no contact).
        rule: which pixels are pressed (:func:`decode_classes`).
        magnitude: ``class`` or ``geometric`` (see the module doc).
        gate: the frame gate's probability, or None for none (see the module doc).
    """
    if magnitude not in MAGNITUDES:
        raise InvalidInputError(f"magnitude must be one of {MAGNITUDES}, got {magnitude!r}")
    if gate is None:
        return next(_decode_all(logits, values, [(rule, magnitude)]))[1]
    prob = logits.softmax(dim=1)
    pressure = next(_decode_all(logits, values, [(rule, magnitude)], prob))[1]
    return apply_gate(pressure, _confidence(prob), gate)


def _decode_all(
    logits: torch.Tensor, values: torch.Tensor, rules: list[tuple[Decode, str]],
    prob: torch.Tensor | None = None,
) -> Iterator[tuple[tuple[Decode, str], torch.Tensor]]:
    """:func:`decode_pressure` under every rule (without the gate), the softmax (``prob``,
    when the caller has it), the argmaxes (the slow part on a CPU: a reduction across
    channels) and the magnitudes computed once."""
    values = values.to(logits.device)
    need_prob = any(r is not None or mg == GEOMETRIC for r, mg in rules)
    if prob is None and need_prob:
        prob = logits.softmax(dim=1)
    geometric: torch.Tensor | None = None
    if prob is not None and any(mg == GEOMETRIC for _, mg in rules):
        q = prob[:, 1:] / prob[:, 1:].sum(dim=1, keepdim=True).clamp(min=1e-12)
        logv = torch.log(values[1:].clamp(min=1e-9))[None, :, None, None]
        geometric = torch.exp((q * logv).sum(dim=1))
    zero = torch.zeros((), device=logits.device)
    argmax = logits.argmax(dim=1) if any(r is None for r, _ in rules) else None
    likeliest = (_likeliest_pressure(prob)
                 if prob is not None and any(r is not None for r, _ in rules) else None)
    for r, mg in rules:
        if r is None:
            assert argmax is not None
            classes = argmax
        else:
            assert prob is not None and likeliest is not None
            classes = _threshold(prob, likeliest, r)
        if mg == CLASS:
            yield (r, mg), values[classes]
        else:
            assert geometric is not None
            yield (r, mg), torch.where(classes > 0, geometric, zero)


def tune_contact_probability(
    batches: Iterable[tuple[torch.Tensor, np.ndarray]],
    values: torch.Tensor,
    candidates: Sequence[float] = CANDIDATES,
    magnitudes: Sequence[str] = MAGNITUDES,
    gates: Sequence[float] = FRAME_CANDIDATES,
) -> dict[str, Any]:
    """The rule that maximises the mean of the three Table I metrics on held-out frames.

    Every pixel rule is decoded once; its frame gates are scored from per-frame terms
    (:class:`~vpec_skills.metrics.FrameTerms`), a gated frame taking the terms of an empty
    prediction.

    Args:
        batches: (logits at the truth's resolution, true pressure in Pa) pairs, one pass.
        values: the gripper's class pressures (Pa), indexed by class.
        candidates: contact probabilities to try beside the argmax.
        magnitudes: magnitude rules to try with each (the first wins ties).
        gates: frame-gate probabilities to try with each pixel rule beside no gate (only those
            above the pixel threshold; no gate wins ties).

    Returns:
        ``contact_probability`` (None when the argmax wins), ``magnitude``,
        ``frame_probability`` (None for no gate), ``score`` and ``metrics`` of the chosen rule,
        and ``scan``: every rule's metrics, keyed by :func:`describe`.
    """
    pixel_rules = [(r, mg) for mg in magnitudes
                   for r in [None, *(check_probability(c) for c in candidates)]]
    gate_list = [check_probability(q) for q in gates]
    terms: dict[tuple[Decode, str], list[FrameTerms]] = {r: [] for r in pixel_rules}
    empty: list[FrameTerms] = []
    confidence: list[np.ndarray] = []
    for logits, truth in batches:
        prob = logits.softmax(dim=1)
        for rule, pressure in _decode_all(logits, values, pixel_rules, prob):
            terms[rule].append(frame_terms(pressure.cpu().numpy(), truth))
        empty.append(frame_terms(np.zeros_like(truth), truth))
        confidence.append(_confidence(prob).cpu().numpy())
    if not empty:
        raise InvalidInputError("no frames to tune the decoding on")
    none = FrameTerms.concat(empty)
    conf = np.concatenate(confidence)
    scan: dict[str, dict[str, float]] = {}
    rules: list[tuple[Decode, str, Decode]] = []
    for (r, mg), per in terms.items():
        t = FrameTerms.concat(per)
        for q in [None, *(q for q in gate_list if r is None or q > r)]:
            acc = PressureMetrics()
            acc.add(t if q is None else t.where(conf >= q, none))
            scan[describe(r, mg, q)] = acc.result()
            rules.append((r, mg, q))

    def score(rule: tuple[Decode, str, Decode]) -> float:
        m = scan[describe(*rule)]
        return (m["temporal_accuracy"] + m["contact_iou"] + m["volumetric_iou"]) / 3.0

    best = max(rules, key=score)
    return {"contact_probability": best[0], "magnitude": best[1], "frame_probability": best[2],
            "score": score(best), "metrics": scan[describe(*best)], "scan": scan}

