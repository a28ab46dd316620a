"""Tiny synthetic VPEC sequences for vpecnet tests: a dark disc marks where the pressure is."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from vpec_skills.data.sequence import CameraCalibration, SequenceWriter
from vpec_skills.pressure import warp_to_image

W, H = 96, 80


def _cal() -> CameraCalibration:
    K = np.array([[150.0, 0, W / 2], [0, 150.0, H / 2], [0, 0, 1]])
    R = cv2.Rodrigues(np.array([np.pi + 0.3, 0.0, 0.0]))[0]
    cam = np.array([0.115, 0.065 + 0.5 * np.sin(0.3), 0.5 * np.cos(0.3)])
    return CameraCalibration.from_pose(K, R, -R @ cam, W, H)


def make_sequences(root: Path, n: int = 3, frames: int = 6, seed: int = 0) -> Path:
    """Tiny sequences where a dark disc in the image marks where the pressure is."""
    rng = np.random.default_rng(seed)
    cal = _cal()
    for s in range(n):
        with SequenceWriter(root / f"seq{s}", [cal], "tendon") as w:
            for t in range(frames):
                p = np.zeros((105, 185))
                if rng.random() < 0.8:
                    r, c = rng.integers(25, 80), rng.integers(30, 155)
                    p[r - 12 : r + 12, c - 12 : c + 12] = rng.uniform(5, 40)
                img = np.full((H, W, 3), 200, np.uint8)
                mask = warp_to_image(p, 0.00125, cal.homography, W, H) > 1.0
                img[mask] = (30, 30, 30)
                w.add([img], p, 0.1 * t)
    return root
