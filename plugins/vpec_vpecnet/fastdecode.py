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


def decode_frame(
    logits: F32, values: npt.ArrayLike, rule: Decode = None, magnitude: str = CLASS,
    gate: Decode = None,
) -> F32:
    """Per-pixel pressure (H, W), in the units of ``values``, from one frame's logits (9, H, W).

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
    if gate is not None:
        assert contact is not None
        if float(contact.max()) < gate:
            return np.zeros_like(pressure)
    return pressure


def decode_batch(
    logits: F32, values: npt.ArrayLike, rule: Decode = None, magnitude: str = CLASS,
    gate: Decode = None,
) -> F32:
    """:func:`decode_frame` on each frame of logits (N, 9, H, W): pressure (N, H, W)."""
    return np.stack([decode_frame(np.asarray(one, np.float32), values, rule, magnitude, gate)
                     for one in logits])
