"""Pictures of pressure: heat maps, overlays, markers, text, PNGs, videos and force plots.

Pure numpy, OpenCV and matplotlib (Agg backend), so it works headless. Every image in and out is
RGB uint8 (H, W, 3); pressures are Pa.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, Self

import cv2
import numpy as np
import numpy.typing as npt

from vpec_skills.errors import InvalidInputError
from vpec_skills.types import UInt8Array

Color = tuple[int, int, int]

RED: Color = (230, 40, 40)
GREEN: Color = (40, 220, 60)
BLUE: Color = (50, 110, 255)
YELLOW: Color = (250, 220, 40)
WHITE: Color = (255, 255, 255)
CYAN: Color = (40, 220, 230)
MAGENTA: Color = (230, 60, 230)


def _check_rgb(image: npt.ArrayLike, what: str = "image") -> UInt8Array:
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3:
        raise InvalidInputError(f"{what} must be RGB with shape (H, W, 3), got {img.shape}")
    if img.dtype != np.uint8:
        raise InvalidInputError(f"{what} must be uint8, got dtype {img.dtype}")
    return img


def _norm(pressure_pa: npt.ArrayLike, vmax_pa: float | None) -> npt.NDArray[np.float32]:
    p = np.nan_to_num(np.asarray(pressure_pa, dtype=np.float64), nan=0.0)
    if p.ndim != 2:
        raise InvalidInputError(f"pressure must be 2-D, got shape {p.shape}")
    top = float(vmax_pa) if vmax_pa is not None else float(p.max(initial=0.0))
    if top <= 0:
        return np.zeros(p.shape, np.float32)
    return np.clip(p / top, 0.0, 1.0).astype(np.float32)


def heatmap(pressure_pa: npt.ArrayLike, vmax_pa: float | None = None) -> UInt8Array:
    """Colour a pressure image (Pa) with a perceptual map (inferno); black is zero pressure.

    ``vmax_pa`` fixes the top of the scale (so frames of a video compare); default = the maximum.
    """
    n = _norm(pressure_pa, vmax_pa)
    bgr = cv2.applyColorMap((n * 255).astype(np.uint8), cv2.COLORMAP_INFERNO)
    return np.ascontiguousarray(bgr[..., ::-1])


def overlay(
    image_rgb: npt.ArrayLike,
    pressure_pa: npt.ArrayLike,
    alpha: float = 0.6,
    vmax_pa: float | None = None,
    min_pa: float = 1.0,
) -> UInt8Array:
    """Blend the heat map onto the image where pressure exceeds ``min_pa``, weighted by pressure.

    Zero-pressure pixels keep the camera image untouched, so the scene stays readable.
    """
    img = _check_rgb(image_rgb)
    p = np.nan_to_num(np.asarray(pressure_pa, dtype=np.float64), nan=0.0)
    if p.shape != img.shape[:2]:
        raise InvalidInputError(f"pressure shape {p.shape} differs from image {img.shape[:2]}")
    heat = heatmap(p, vmax_pa).astype(np.float32)
    n = _norm(p, vmax_pa)
    w = np.where(p > min_pa, alpha * np.sqrt(n), 0.0)[..., None].astype(np.float32)
    out = img.astype(np.float32) * (1.0 - w) + heat * w
    res: UInt8Array = np.clip(out, 0, 255).astype(np.uint8)
    return res


def draw_markers(
    image: npt.ArrayLike,
    points: npt.ArrayLike | None,
    color: Color = GREEN,
    label: str | None = None,
    radius: int = 6,
    marker: str = "circle",
) -> UInt8Array:
    """Draw points (N, 2) in pixels (u, v) on a copy of ``image``; ``label`` beside the first.

    ``marker`` is "circle" or "cross". None or an empty array draws nothing.
    """
    out = _check_rgb(image).copy()
    if points is None:
        return out
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    for i, (u, v) in enumerate(pts):
        if not (np.isfinite(u) and np.isfinite(v)):
            continue
        c = (int(np.rint(u)), int(np.rint(v)))
        if marker == "cross":
            cv2.drawMarker(out, c, color, cv2.MARKER_CROSS, 2 * radius, 2, cv2.LINE_AA)
        else:
            cv2.circle(out, c, radius, color, 2, cv2.LINE_AA)
        if label and i == 0:
            put_text(out, label, (c[0] + radius + 3, c[1] - radius), color=color, inplace=True)
    return out


def draw_polyline(
    image: npt.ArrayLike, points: npt.ArrayLike, color: Color = CYAN, closed: bool = False
) -> UInt8Array:
    """Draw a path through points (N, 2) in pixels on a copy of ``image``."""
    out = _check_rgb(image).copy()
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) >= 2:
        cv2.polylines(out, [np.round(pts).astype(np.int32)], closed, color, 1, cv2.LINE_AA)
    return out


def put_text(
    image: npt.ArrayLike,
    text: str,
    org: tuple[int, int] = (8, 20),
    color: Color = WHITE,
    scale: float = 0.5,
    inplace: bool = False,
) -> UInt8Array:
    """Write ``text`` at ``org`` (u, v of the baseline start), with a dark outline for contrast."""
    out = _check_rgb(image)
    if not inplace:
        out = out.copy()
    o = (int(org[0]), int(org[1]))
    cv2.putText(out, text, o, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(out, text, o, cv2.FONT_HERSHEY_SIMPLEX, scale, color, 1, cv2.LINE_AA)
    return out


def save_png(path: str | Path, rgb: npt.ArrayLike) -> Path:
    """Write an RGB image (uint8 RGB or a 2-D heat-mappable array) as a PNG; returns the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    arr = np.asarray(rgb)
    img = heatmap(arr) if arr.ndim == 2 else _check_rgb(arr)
    if not cv2.imwrite(str(p), np.ascontiguousarray(img[..., ::-1])):
        raise OSError(f"could not write PNG {p}")
    return p


def hstack(images: Sequence[npt.ArrayLike]) -> UInt8Array:
    """Put RGB images side by side, padding shorter ones at the bottom with black."""
    imgs = [_check_rgb(i) for i in images]
    h = max(i.shape[0] for i in imgs)
    padded = [np.pad(i, ((0, h - i.shape[0]), (0, 0), (0, 0))) for i in imgs]
    return np.ascontiguousarray(np.hstack(padded))


class VideoWriter:
    """Write RGB frames to an mp4 (OpenCV, ``mp4v``); the size is fixed by the first frame.

    A context manager; ``close()`` is idempotent. Frames of another size are resized to fit.
    """

    def __init__(self, path: str | Path, fps: float = 12.0) -> None:
        if fps <= 0:
            raise InvalidInputError(f"fps must be positive, got {fps}")
        self.path = Path(path)
        self.fps = float(fps)
        self.frames = 0
        self._writer: cv2.VideoWriter | None = None
        self._size: tuple[int, int] | None = None

    def write(self, rgb: npt.ArrayLike) -> None:
        """Append one RGB uint8 frame."""
        img = _check_rgb(rgb, "video frame")
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            h, w = img.shape[:2]
            self._size = (w, h)
            fourcc = cv2.VideoWriter.fourcc(*"mp4v")
            self._writer = cv2.VideoWriter(str(self.path), fourcc, self.fps, (w, h))
            if not self._writer.isOpened():
                self._writer = None
                raise OSError(f"OpenCV could not open video {self.path} for writing")
        assert self._size is not None
        if (img.shape[1], img.shape[0]) != self._size:
            img = np.asarray(
                cv2.resize(img, self._size, interpolation=cv2.INTER_AREA), dtype=np.uint8
            )
        self._writer.write(np.ascontiguousarray(img[..., ::-1]))
        self.frames += 1

    def close(self) -> None:
        """Finish the file."""
        if self._writer is not None:
            self._writer.release()
            self._writer = None

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def force_plot(
    path: str | Path,
    t: Sequence[float] | npt.ArrayLike,
    series: Mapping[str, Sequence[float] | npt.ArrayLike],
    target: float | None = None,
    tolerance: float | None = None,
    title: str = "",
    ylabel: str = "force (N)",
    xlabel: str = "time (s)",
) -> Path:
    """Plot several series against time (e.g. estimated, filtered and true force) to a PNG.

    ``target`` draws a dashed line, ``tolerance`` a band around it.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tt = np.asarray(t, dtype=np.float64)
    fig, ax = plt.subplots(figsize=(7, 3.5), dpi=110)
    try:
        for name, ys in series.items():
            y = np.asarray(ys, dtype=np.float64)
            if y.shape != tt.shape:
                raise InvalidInputError(
                    f"series {name!r} has {y.shape[0] if y.ndim else 0} points, time has {len(tt)}"
                )
            ax.plot(tt, y, label=name, linewidth=1.4)
        if target is not None:
            ax.axhline(target, color="k", linestyle="--", linewidth=1.0, label="target")
            if tolerance is not None:
                ax.axhspan(target - tolerance, target + tolerance, color="k", alpha=0.08)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        if title:
            ax.set_title(title)
        ax.grid(True, alpha=0.3)
        if series or target is not None:
            ax.legend(loc="best", fontsize=8)
        fig.tight_layout()
        fig.savefig(p)
    finally:
        plt.close(fig)
    return p


def path_plot(
    path: str | Path,
    paths: Mapping[str, npt.ArrayLike],
    title: str = "",
    unit: str = "px",
    invert_y: bool = True,
    **style: Any,
) -> Path:
    """Plot 2-D paths (N, 2), e.g. reference, open-loop and closed-loop traces, to a PNG."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(5, 5), dpi=110)
    try:
        for name, pts in paths.items():
            a = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
            ax.plot(a[:, 0], a[:, 1], label=name, **style)
        ax.set_aspect("equal")
        if invert_y:
            ax.invert_yaxis()
        ax.set_xlabel(f"u ({unit})" if unit == "px" else f"x ({unit})")
        ax.set_ylabel(f"v ({unit})" if unit == "px" else f"y ({unit})")
        if title:
            ax.set_title(title)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        fig.tight_layout()
        fig.savefig(p)
    finally:
        plt.close(fig)
    return p
