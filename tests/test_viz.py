"""Tests of vpec_skills.viz: heat maps, overlays, markers, PNGs, videos and plots."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from vpec_skills import viz
from vpec_skills.errors import InvalidInputError


def _pressure() -> np.ndarray:
    p = np.zeros((40, 60))
    p[10:20, 10:20] = 5000.0
    p[25:30, 40:50] = 10000.0
    return p


def test_heatmap_is_rgb_black_at_zero_and_bright_at_max() -> None:
    h = viz.heatmap(_pressure())
    assert h.shape == (40, 60, 3) and h.dtype == np.uint8
    assert h[0, 0].sum() < 30
    assert h[27, 45].sum() > h[15, 15].sum() > h[0, 0].sum()


def test_heatmap_fixed_scale_saturates() -> None:
    h = viz.heatmap(_pressure(), vmax_pa=5000.0)
    assert np.array_equal(h[15, 15], h[27, 45])


def test_overlay_keeps_pixels_without_pressure() -> None:
    img = np.full((40, 60, 3), 100, np.uint8)
    out = viz.overlay(img, _pressure())
    assert np.array_equal(out[0, 0], img[0, 0])
    assert not np.array_equal(out[27, 45], img[27, 45])


def test_overlay_rejects_size_mismatch() -> None:
    with pytest.raises(InvalidInputError, match="differs"):
        viz.overlay(np.zeros((10, 10, 3), np.uint8), np.zeros((5, 5)))


def test_markers_and_text_draw_on_a_copy() -> None:
    img = np.zeros((50, 50, 3), np.uint8)
    out = viz.draw_markers(img, [[25, 25]], viz.GREEN, label="x", marker="cross")
    out = viz.put_text(out, "hi", (2, 12))
    assert img.sum() == 0
    assert out[25, 25, 1] > 100
    assert viz.draw_markers(img, None).sum() == 0


def test_save_png_roundtrip(tmp_path: Path) -> None:
    img = np.zeros((8, 9, 3), np.uint8)
    img[..., 0] = 200
    p = viz.save_png(tmp_path / "a" / "x.png", img)
    read = cv2.imread(str(p))
    assert read is not None
    assert np.array_equal(read[..., ::-1], img)


def test_video_writer_writes_frames(tmp_path: Path) -> None:
    path = tmp_path / "v.mp4"
    with viz.VideoWriter(path, fps=10) as vw:
        for i in range(5):
            vw.write(np.full((48, 64, 3), i * 40, np.uint8))
        vw.write(np.zeros((10, 10, 3), np.uint8))
    assert vw.frames == 6
    cap = cv2.VideoCapture(str(path))
    n = 0
    while cap.read()[0]:
        n += 1
    assert n == 6


def test_force_plot_writes_png_and_checks_lengths(tmp_path: Path) -> None:
    t = np.linspace(0, 1, 20)
    series = {"est": t * 3, "gt": t * 3.1}
    p = viz.force_plot(tmp_path / "f.png", t, series, target=3, tolerance=0.3)
    assert p.exists() and p.stat().st_size > 1000
    with pytest.raises(InvalidInputError, match="points"):
        viz.force_plot(tmp_path / "g.png", t, {"bad": [1, 2]})


def test_path_plot(tmp_path: Path) -> None:
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], float)
    assert viz.path_plot(tmp_path / "p.png", {"ref": sq, "cl": sq + 0.05}).exists()
