"""The paper's pressure-estimation metrics, accumulated over a whole dataset.

Each is a ratio of sums over all pixels of all frames (as VPEC's evaluation does), not a mean of
per-frame values, so frames with little contact do not dominate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from vpec_skills.errors import InvalidInputError
from vpec_skills.pressure import CONTACT_THRESHOLD_PA


@dataclass(frozen=True)
class FrameTerms:
    """What each of N frames adds to :class:`PressureMetrics`, one entry per frame.

    Kept per frame so a rule that decides per frame (say, a whole frame called empty) can be
    scored by picking each frame's terms, without decoding the frames again.
    """

    pred_contact: npt.NDArray[np.bool_]
    true_contact: npt.NDArray[np.bool_]
    inter: npt.NDArray[np.int64]
    union: npt.NDArray[np.int64]
    vol_min: npt.NDArray[np.float64]
    vol_max: npt.NDArray[np.float64]
    abs_err: npt.NDArray[np.float64]
    pixels: npt.NDArray[np.int64]

    @staticmethod
    def concat(parts: Sequence[FrameTerms]) -> FrameTerms:
        """The frames of ``parts``, one after another."""
        if not parts:
            raise InvalidInputError("no frame terms to join")
        return FrameTerms(**{f: np.concatenate([getattr(p, f) for p in parts])
                             for f in FrameTerms.__dataclass_fields__})

    def where(self, keep: npt.ArrayLike, other: FrameTerms) -> FrameTerms:
        """These terms on the frames where ``keep`` is true, ``other``'s elsewhere."""
        k = np.asarray(keep, dtype=bool)
        if k.shape != self.pred_contact.shape or other.pred_contact.shape != k.shape:
            raise InvalidInputError(
                f"keep has shape {k.shape}; the terms hold {self.pred_contact.shape} frames"
            )
        return FrameTerms(**{f: np.where(k, getattr(self, f), getattr(other, f))
                             for f in self.__dataclass_fields__})


def frame_terms(
    pred_pa: npt.ArrayLike, gt_pa: npt.ArrayLike, threshold_pa: float = CONTACT_THRESHOLD_PA
) -> FrameTerms:
    """Per-frame terms of one frame, or a batch (N, H, W), of predicted and true pressure (Pa)."""
    pred = np.asarray(pred_pa, dtype=np.float64)
    gt = np.asarray(gt_pa, dtype=np.float64)
    if pred.shape != gt.shape:
        raise InvalidInputError(f"prediction shape {pred.shape} differs from truth {gt.shape}")
    if pred.ndim == 2:
        pred, gt = pred[None], gt[None]
    if pred.ndim != 3:
        raise InvalidInputError(f"expected (H, W) or (N, H, W) pressure, got {pred.shape}")
    if not (np.all(np.isfinite(pred)) and np.all(np.isfinite(gt))):
        raise InvalidInputError("pressure contains NaN or infinity")
    pred = np.clip(pred, 0.0, None)
    gt = np.clip(gt, 0.0, None)
    pc = pred >= threshold_pa
    gc = gt >= threshold_pa
    ax = (1, 2)
    return FrameTerms(
        pred_contact=np.any(pc, axis=ax, keepdims=False).reshape(-1),
        true_contact=np.any(gc, axis=ax, keepdims=False).reshape(-1),
        inter=np.sum(pc & gc, axis=ax, dtype=np.int64),
        union=np.sum(pc | gc, axis=ax, dtype=np.int64),
        vol_min=np.minimum(pred, gt).sum(axis=ax), vol_max=np.maximum(pred, gt).sum(axis=ax),
        abs_err=np.abs(pred - gt).sum(axis=ax),
        pixels=np.full(pred.shape[0], pred.shape[1] * pred.shape[2], dtype=np.int64),
    )


@dataclass
class PressureMetrics:
    """Accumulates temporal accuracy, contact IoU, volumetric IoU and MAE.

    Args:
        threshold_pa: contact threshold (Pa); VPEC uses 1.0 kPa for both grippers.
    """

    threshold_pa: float = CONTACT_THRESHOLD_PA
    frames: int = 0
    temporal_correct: int = 0
    contact_inter: int = 0
    contact_union: int = 0
    vol_min: float = 0.0
    vol_max: float = 0.0
    abs_err: float = 0.0
    pixels: int = 0

    def update(self, pred_pa: npt.ArrayLike, gt_pa: npt.ArrayLike) -> None:
        """Add one frame, or a batch (N, H, W), of predicted and true pressure (Pa)."""
        self.add(frame_terms(pred_pa, gt_pa, self.threshold_pa))

    def add(self, terms: FrameTerms) -> None:
        """Add the per-frame terms of :func:`frame_terms` (computed at this threshold)."""
        self.frames += len(terms.pred_contact)
        self.temporal_correct += int(np.sum(terms.pred_contact == terms.true_contact))
        self.contact_inter += int(terms.inter.sum())
        self.contact_union += int(terms.union.sum())
        self.vol_min += float(terms.vol_min.sum())
        self.vol_max += float(terms.vol_max.sum())
        self.abs_err += float(terms.abs_err.sum())
        self.pixels += int(terms.pixels.sum())

    def merge(self, other: PressureMetrics) -> None:
        """Add another accumulator's sums (e.g. from a parallel worker)."""
        if other.threshold_pa != self.threshold_pa:
            raise InvalidInputError("cannot merge metrics with different thresholds")
        self.frames += other.frames
        self.temporal_correct += other.temporal_correct
        self.contact_inter += other.contact_inter
        self.contact_union += other.contact_union
        self.vol_min += other.vol_min
        self.vol_max += other.vol_max
        self.abs_err += other.abs_err
        self.pixels += other.pixels

    def result(self) -> dict[str, float]:
        """The metrics: fractions in [0, 1] and MAE in Pa. An empty union counts as IoU 1."""
        if self.frames == 0:
            raise InvalidInputError("no frames were accumulated")
        return {
            "frames": float(self.frames),
            "temporal_accuracy": self.temporal_correct / self.frames,
            "contact_iou": self.contact_inter / self.contact_union if self.contact_union else 1.0,
            "volumetric_iou": self.vol_min / self.vol_max if self.vol_max > 0 else 1.0,
            "mae_pa": self.abs_err / self.pixels,
        }
