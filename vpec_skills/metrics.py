"""The paper's pressure-estimation metrics, accumulated over a whole dataset.

Each is a ratio of sums over all pixels of all frames (as VPEC's evaluation does), not a mean of
per-frame values, so frames with little contact do not dominate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from vpec_skills.errors import InvalidInputError
from vpec_skills.pressure import CONTACT_THRESHOLD_PA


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
        pc = pred >= self.threshold_pa
        gc = gt >= self.threshold_pa
        self.frames += pred.shape[0]
        self.temporal_correct += int(np.sum(pc.any(axis=(1, 2)) == gc.any(axis=(1, 2))))
        self.contact_inter += int(np.sum(pc & gc))
        self.contact_union += int(np.sum(pc | gc))
        self.vol_min += float(np.minimum(pred, gt).sum())
        self.vol_max += float(np.maximum(pred, gt).sum())
        self.abs_err += float(np.abs(pred - gt).sum())
        self.pixels += pred.size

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
