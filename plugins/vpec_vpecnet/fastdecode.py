""":func:`~vpec_vpecnet.decode.decode_pressure` in NumPy, one (H, W) plane at a time.

The estimator's hot path. Torch reduces across the channel axis of an (N, 9, H, W) tensor with
strided reads, and on two CPU cores that took longer than the light network itself; here each
class is a contiguous plane and every reduction is an elementwise pass over nine of them.
The rules are the same (:mod:`vpec_vpecnet.decode`): softmax with the maximum subtracted, the
pressed test on ``1 - P(no contact)``, the likeliest pressure class (the softmax keeps the
logits' order, so it is the argmax of the pressure logits), and the geometric magnitude from
the pressure classes' probabilities renormalised, so the output matches torch's to float
rounding.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from vpec_skills.errors import InvalidInputError
from vpec_vpecnet.decode import CLASS, GEOMETRIC, MAGNITUDES, Decode

F32 = npt.NDArray[np.float32]


def _softmax_parts(logits: F32, top: F32) -> tuple[F32, F32, F32]:
    """exp(logits - top) per class, their sum, and the pressure classes' sum, per pixel."""
    e = np.exp(logits - top)
    rest = e[1:].sum(axis=0)
    return e, e[0] + rest, rest


def first_argmax(planes: F32, top: F32) -> npt.NDArray[np.intp]:
    """``planes.argmax(axis=0)`` given the maximum ``top``: the first plane equal to it.

    NumPy's argmax across the first axis of a C-ordered array reads it with strides, several
    times slower than these elementwise passes.
    """
    idx = np.zeros(top.shape, np.intp)
    for k in range(len(planes) - 1, -1, -1):
        idx = np.where(planes[k] == top, k, idx)
    return idx


def _decode_pixels(
    logits: F32, v: F32, rule: Decode, magnitude: str, gate: Decode
) -> tuple[F32, F32 | None]:
    """Pressure and contact probability (None when no rule needs it) of the pixels ``logits``
    (9, ...) holds, by :mod:`vpec_vpecnet.decode`'s rules."""
    top_pressed = logits[1:].max(axis=0)
    top = np.maximum(logits[0], top_pressed)
    need_prob = rule is not None or gate is not None or magnitude == GEOMETRIC
    e, total, rest = (_softmax_parts(logits, top) if need_prob
                      else (logits, logits[0], logits[0]))
    contact = 1.0 - e[0] / total if rule is not None or gate is not None else None
    if rule is None:
        classes = first_argmax(logits, top)
    else:
        assert contact is not None
        likeliest = first_argmax(logits[1:], top_pressed) + 1
        classes = np.where(contact >= np.float32(rule), likeliest, 0)
    if magnitude == CLASS:
        pressure: F32 = v[classes]
    else:
        logv = np.log(np.maximum(v[1:], np.float32(1e-9)))
        weighted = np.tensordot(logv, e[1:], axes=(0, 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            geometric = np.exp(weighted / rest)
        pressure = np.where(classes > 0, geometric, np.float32(0.0)).astype(np.float32)
    return pressure, contact


def _candidate_floor(rule: Decode, gate: Decode) -> float:
    """A lead of the best pressure logit over no-contact's below which no rule presses a pixel
    or lets it pass the gate (-inf where every pixel has to be decoded).

    Argmax presses only a lead above 0. A contact probability ``p`` needs the eight pressure
    classes to outweigh no contact ``p / (1 - p)`` times, and together they weigh at most eight
    times the best: a lead of ``logit(p) - log 8``. Half a unit of margin covers rounding.
    """
    floors = [] if rule is not None else [0.0]
    for p in (rule, gate):
        if p is None:
            continue
        if not 0.0 < p < 1.0:
            return -math.inf
        floors.append(math.log(p / (1.0 - p)) - math.log(8.0))
    return min(floors) - 0.5


def decode_frame(
    logits: F32, values: npt.ArrayLike, rule: Decode = None, magnitude: str = CLASS,
    gate: Decode = None,
) -> F32:
    """Per-pixel pressure (H, W), in the units of ``values``, from one frame's logits (9, H, W).

    Only the pixels whose best pressure logit leads no contact's by enough to be pressed are
    decoded (:func:`_candidate_floor`): in a frame of a gripper a few per cent are, and the
    others are exactly 0 by every rule. They are picked by flat index: NumPy's row-and-column
    indexing took five times as long where most pixels are candidates (an untrained network).

    Args:
        logits: the network's output for one frame.
        values: the gripper's class pressures, indexed by class (entry 0 is no contact).
        rule: None (VPEC's argmax) or the contact probability a pressed pixel reaches.
        magnitude: ``class`` or ``geometric``.
        gate: the frame gate's probability, or None for none.
    """
    if magnitude not in MAGNITUDES:
        raise InvalidInputError(f"magnitude must be one of {MAGNITUDES}, got {magnitude!r}")
    v = np.asarray(values, dtype=np.float32)
    floor = _candidate_floor(rule, gate)
    if math.isinf(floor):
        out, contact = _decode_pixels(logits, v, rule, magnitude, gate)
    else:
        out = np.zeros(logits.shape[1:], np.float32)
        lead = logits[1:].max(axis=0) - logits[0]
        idx = np.flatnonzero(lead >= np.float32(floor))
        if not idx.size:
            return out
        picked = np.take(logits.reshape(len(logits), -1), idx, axis=1)
        pressure, contact = _decode_pixels(picked, v, rule, magnitude, gate)
        out.reshape(-1)[idx] = pressure
    if gate is not None:
        assert contact is not None
        if float(contact.max()) < gate:
            return np.zeros_like(out)
    return out


def decode_batch(
    logits: F32, values: npt.ArrayLike, rule: Decode = None, magnitude: str = CLASS,
    gate: Decode = None,
) -> F32:
    """:func:`decode_frame` on each frame of logits (N, 9, H, W): pressure (N, H, W)."""
    return np.stack([decode_frame(np.asarray(one, np.float32), values, rule, magnitude, gate)
                     for one in logits])
