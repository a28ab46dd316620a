"""The paper's metrics for VPEC-Net on held-out sequences, as VPEC computes them.

As in VPEC's evaluator: the test-time crop (1.1 x the sensor's box) at 480 x 384, prediction =
the decoded class (VPEC's argmax, or the checkpoint's tuned contact threshold, see
:mod:`vpec_vpecnet.decode`) as pressure, truth = the sensor's pressure warped into the crop, and
dataset-level sums (:class:`vpec_skills.metrics.PressureMetrics`, contact at 1 kPa).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np
import torch

from vpec_skills.errors import InvalidInputError
from vpec_skills.metrics import PressureMetrics, frame_terms
from vpec_skills.pressure import class_values, pressure_to_class
from vpec_skills.types import Frame, PressureImage
from vpec_skills.utils import progress
from vpec_vpecnet.dataset import PressureCrops, resize_logits
from vpec_vpecnet.decode import CLASS, Decode, decode_pressure, tune_contact_probability
from vpec_vpecnet.model import FPN, FULL_INPUT_SIZE

PAPER_TABLE_I: dict[str, dict[str, float]] = {
    "tendon": {"temporal_accuracy": 0.959, "contact_iou": 0.738, "volumetric_iou": 0.582,
               "mae_pa": 5.3},
    "pneumatic": {"temporal_accuracy": 0.951, "contact_iou": 0.633, "volumetric_iou": 0.520,
                  "mae_pa": 9.7},
}
"""Table I of the paper (held-out real data): fractions, and MAE in Pa."""

METRIC_KEYS = ("temporal_accuracy", "contact_iou", "volumetric_iou", "mae_pa")


def frame_indices(n: int, max_frames: int | None = None) -> np.ndarray:
    """Indices of up to ``max_frames`` of ``n`` frames, evenly spread; refuses an empty set."""
    if n == 0:
        raise ValueError("no frames to evaluate")
    if max_frames is not None and max_frames < n:
        return np.linspace(0, n - 1, max_frames).round().astype(int)
    return np.arange(n)


def eval_dataset(
    sequences: list[Path], model: FPN, gripper: str | None = None, frame_step: int = 1,
    cameras: list[int] | None = None,
) -> PressureCrops:
    """Test-time crops for ``model`` with 480 x 384 pressure targets."""
    return PressureCrops(
        sequences, model.input_size, gripper=gripper, augment=None, frame_step=frame_step,
        cameras=cameras, target_size=FULL_INPUT_SIZE,
    )


def _batches(
    model: FPN, dataset: PressureCrops, idx: np.ndarray, batch_size: int, dev: torch.device,
    desc: str, show_progress: bool,
) -> Iterator[tuple[torch.Tensor, np.ndarray]]:
    """(logits at the truth's resolution, truth in Pa) per batch of the frames ``idx``."""
    bar = progress(total=len(idx), desc=desc, unit="frame",
                   disable=None if show_progress else True)
    was_training = model.training
    model.eval()
    try:
        with torch.inference_mode():
            for i in range(0, len(idx), batch_size):
                xs, ps = zip(*(dataset.raw(int(j)) for j in idx[i : i + batch_size]),
                             strict=True)
                gt = torch.stack(ps)
                logits = resize_logits(model(torch.stack(xs).to(dev)),
                                       (gt.shape[-1], gt.shape[-2]))
                yield logits, gt.numpy()
                bar.update(len(xs))
    finally:
        bar.close()
        model.train(was_training)


def evaluate_model(
    model: FPN,
    dataset: PressureCrops,
    gripper: str,
    max_frames: int | None = None,
    batch_size: int = 8,
    device: torch.device | None = None,
    seed: int = 0,
    show_progress: bool = True,
    decode: Decode = None,
    magnitude: str = CLASS,
    frame_gate: Decode = None,
    record: list[tuple[bool, bool, float]] | None = None,
) -> dict[str, float]:
    """Metrics of ``model`` on (up to ``max_frames`` of, evenly spread) ``dataset``.

    ``decode``, ``magnitude`` and ``frame_gate`` are the rules of :mod:`vpec_vpecnet.decode`
    (None, "class" and None: VPEC's argmax). With ``record``, each frame's (true contact, read
    contact, sensor force in N) is appended to it in the same pass.

    Returns:
        temporal_accuracy, contact_iou, volumetric_iou (fractions), mae_pa (Pa), frames.
    """
    dev = device or next(model.parameters()).device
    idx = frame_indices(len(dataset), max_frames)
    values = torch.as_tensor(class_values(gripper), dtype=torch.float32, device=dev)
    metrics = PressureMetrics()
    k = 0
    for logits, gt in _batches(model, dataset, idx, batch_size, dev, "evaluate", show_progress):
        pred = decode_pressure(logits, values, decode, magnitude, frame_gate).cpu().numpy()
        terms = frame_terms(pred, gt, metrics.threshold_pa)
        metrics.add(terms)
        if record is not None:
            for true, read in zip(terms.true_contact, terms.pred_contact, strict=True):
                record.append((bool(true), bool(read), dataset.sensor_force(int(idx[k]))))
                k += 1
    return {key: float(v) for key, v in metrics.result().items()}


FORCE_EDGES_N = (0.3, 0.5, 1.0, 3.0)
"""Where :func:`evaluate_by_force` splits the contact frames by their true force (N)."""


def evaluate_by_force(
    model: FPN,
    dataset: PressureCrops,
    gripper: str,
    edges_n: tuple[float, ...] = FORCE_EDGES_N,
    **kw: Any,
) -> tuple[dict[str, float], list[dict[str, Any]]]:
    """:func:`evaluate_model`'s metrics (``kw`` are its options), and where temporal
    accuracy's errors lie.

    The frames with contact are split by the sensor's total force at ``edges_n``, each band
    with how many of its frames read empty (misses); a last row counts the frames without
    contact and how many read pressed (phantoms). A model that misses only its lightest
    touches is told apart from one that misses at random, which one figure cannot do.

    Returns:
        (metrics, rows): rows of ``from_n``, ``to_n`` (None: no upper bound), ``frames`` and
        ``missed``, then one of ``contact`` False, ``frames`` and ``phantoms``.
    """
    edges = [float(e) for e in edges_n]
    if any(b <= a for a, b in pairwise(edges)) or any(e <= 0 for e in edges):
        raise InvalidInputError(f"force edges must be positive and increasing, got {edges_n}")
    seen: list[tuple[bool, bool, float]] = []
    metrics = evaluate_model(model, dataset, gripper, record=seen, **kw)
    lows = [0.0, *edges]
    highs: list[float | None] = [*edges, None]
    rows: list[dict[str, Any]] = []
    for lo, hi in zip(lows, highs, strict=True):
        band = [pred for true, pred, f in seen
                if true and f >= lo and (hi is None or f < hi)]
        rows.append({"from_n": lo, "to_n": hi, "frames": len(band),
                     "missed": sum(not p for p in band)})
    empty = [pred for true, pred, _ in seen if not true]
    rows.append({"contact": False, "frames": len(empty), "phantoms": sum(empty)})
    return metrics, rows


FORCE_BAND_N = (1.0, 6.0)
"""The true forces (N) :func:`force_error` judges the estimate's force on: the contact the
skills regulate."""


def force_error(
    estimate: Callable[[Frame], PressureImage],
    sequences: list[Path],
    cameras: list[int] | None = None,
    band_n: tuple[float, float] = FORCE_BAND_N,
    max_frames: int | None = None,
) -> dict[str, float]:
    """The estimate's total force against the sensor's on the frames whose true force lies in
    ``band_n``: what a force loop sees, through the estimator as it runs on a robot (its crop,
    decoding and force calibration), not the per-pixel figures.

    Args:
        estimate: an estimator's ``estimate`` (frame -> pressure image).
        sequences: VPEC sequences (each frame's homography is its calibration's).
        cameras: which cameras (default all).
        band_n: the true forces judged (N).
        max_frames: at most this many frames, evenly spread.

    Returns:
        force_mae_n and force_bias_n (estimate - truth, N), force_frames; NaN with no frame.
    """
    from vpec_skills.data.sequence import SequenceReader

    items = []
    for seq in sequences:
        r = SequenceReader(seq)
        for t in range(r.num_frames):
            f = float(r.sensor_frame(t).force)
            if band_n[0] <= f <= band_n[1]:
                items += [(r, t, c, f) for c in (cameras or range(r.num_cameras))
                          if c < r.num_cameras]
    if not items:
        return {"force_mae_n": math.nan, "force_bias_n": math.nan, "force_frames": 0.0}
    idx = frame_indices(len(items), max_frames)
    err = np.array([estimate(items[i][0].frame(items[i][1], items[i][2])).force - items[i][3]
                    for i in idx])
    return {"force_mae_n": float(np.abs(err).mean()), "force_bias_n": float(err.mean()),
            "force_frames": float(len(err))}


def format_by_force(rows: list[dict[str, Any]]) -> str:
    """:func:`evaluate_by_force`'s rows as a small plain-text table."""
    lines = [f"  {'true force (N)':<16} {'frames':>7} {'read wrong':>11}"]
    for r in rows:
        if r.get("contact") is False:
            label, wrong = "no contact", r["phantoms"]
        else:
            hi = r["to_n"]
            label = f">= {r['from_n']:g}" if hi is None else f"{r['from_n']:g}-{hi:g}"
            wrong = r["missed"]
        share = f" ({100 * wrong / r['frames']:.0f}%)" if r["frames"] else ""
        lines.append(f"  {label:<16} {r['frames']:>7} {wrong:>6}{share}")
    return "\n".join(lines)


def tune_decode(
    model: FPN,
    dataset: PressureCrops,
    gripper: str,
    max_frames: int | None = None,
    batch_size: int = 8,
    show_progress: bool = True,
) -> dict[str, Any]:
    """The decoding rules that decode ``model`` best on ``dataset`` (held-out frames);
    see :func:`vpec_vpecnet.decode.tune_contact_probability`."""
    dev = next(model.parameters()).device
    idx = frame_indices(len(dataset), max_frames)
    values = torch.as_tensor(class_values(gripper), dtype=torch.float32, device=dev)
    batches = _batches(model, dataset, idx, batch_size, dev, "tune decode", show_progress)
    return tune_contact_probability(batches, values)


def resolution_bound(
    dataset: PressureCrops,
    gripper: str,
    grid: tuple[int, int],
    max_frames: int | None = None,
) -> dict[str, float]:
    """The metrics of a perfect model whose logits live on a ``grid`` (width, height) lattice.

    The true class map of each evaluation frame is one-hot encoded, area-averaged onto ``grid``
    and upsampled bilinearly to the 480 x 384 target, as a network's coarse logits are: the
    argmax of that is the best such a network can do. The light layout without the fine block
    puts its logits on a 60 x 48 grid, with it on 120 x 96.
    """
    idx = frame_indices(len(dataset), max_frames)
    values = torch.as_tensor(class_values(gripper), dtype=torch.float32)
    metrics = PressureMetrics()
    for j in idx:
        _, p = dataset.raw(int(j))
        y = torch.from_numpy(pressure_to_class(p.numpy(), gripper))
        onehot = torch.nn.functional.one_hot(y, len(values)).permute(2, 0, 1)[None].float()
        coarse = torch.nn.functional.adaptive_avg_pool2d(onehot, (grid[1], grid[0]))
        pred = values[resize_logits(coarse, (p.shape[-1], p.shape[-2])).argmax(dim=1)]
        metrics.update(pred.numpy(), p[None].numpy())
    return {k: float(v) for k, v in metrics.result().items()}


def meets_table_i(result: dict[str, float], gripper: str) -> dict[str, bool]:
    """Whether each of temporal accuracy, contact IoU and volumetric IoU reaches Table I."""
    ref = PAPER_TABLE_I[gripper]
    return {k: result[k] >= ref[k] for k in ("temporal_accuracy", "contact_iou", "volumetric_iou")}


def format_table(rows: dict[str, dict[str, Any]]) -> str:
    """A plain-text table of results per gripper beside the paper's Table I."""
    width = max([10, *(len(g) for g in rows)])
    head = f"{'gripper':<{width}} {'':<6} {'frames':>7} {'temp.acc':>9} {'cont.IoU':>9} " \
           f"{'vol.IoU':>9} {'MAE (Pa)':>9}  decode"
    lines = [head, "-" * len(head)]
    for g, r in rows.items():
        lines.append(
            f"{g:<{width}} {'ours':<6} {int(r.get('frames', 0)):>7} "
            f"{100 * r['temporal_accuracy']:>8.1f}% {100 * r['contact_iou']:>8.1f}% "
            f"{100 * r['volumetric_iou']:>8.1f}% {r['mae_pa']:>9.1f}  {r.get('decode', '')}"
        )
        ref = PAPER_TABLE_I.get(str(r.get("gripper", g)))
        if ref:
            lines.append(
                f"{'':<{width}} {'paper':<6} {'':>7} {100 * ref['temporal_accuracy']:>8.1f}% "
                f"{100 * ref['contact_iou']:>8.1f}% {100 * ref['volumetric_iou']:>8.1f}% "
                f"{ref['mae_pa']:>9.1f}"
            )
    return "\n".join(lines)


def save_figures(
    model: FPN,
    dataset: PressureCrops,
    gripper: str,
    out_dir: str | Path,
    n: int = 4,
    prefix: str = "",
    decode: Decode = None,
    magnitude: str = CLASS,
    frame_gate: Decode = None,
) -> list[Path]:
    """Write ``n`` pictures (image | truth overlay | estimate overlay) of pressed frames.

    Frames are spread over the dataset, taking those whose true peak pressure is highest in each
    stretch, so the pictures show contact.
    """
    from vpec_skills import viz

    out = Path(out_dir)
    dev = next(model.parameters()).device
    values = torch.as_tensor(class_values(gripper), dtype=torch.float32)
    chunks = np.array_split(np.arange(len(dataset)), n)
    paths = []
    was_training = model.training
    model.eval()
    try:
        for k, chunk in enumerate(chunks):
            if len(chunk) == 0:
                continue
            step = max(1, len(chunk) // 12)
            cand = chunk[::step]
            peaks = [dataset.raw(int(i))[1].max().item() for i in cand]
            j = int(cand[int(np.argmax(peaks))])
            x, gt = dataset.raw(j)
            with torch.inference_mode():
                logits = resize_logits(model(x[None].to(dev)), (gt.shape[-1], gt.shape[-2]))
            pred = decode_pressure(logits, values, decode, magnitude, frame_gate)[0].cpu().numpy()
            rgb = _denormalise(x.numpy(), (gt.shape[-1], gt.shape[-2]))
            vmax = float(max(gt.max().item(), pred.max(), 1.0))
            a = viz.put_text(viz.overlay(rgb, gt.numpy(), vmax_pa=vmax), "truth", (8, 20))
            b = viz.put_text(viz.overlay(rgb, pred, vmax_pa=vmax), "VPEC-Net", (8, 20))
            paths.append(viz.save_png(out / f"{prefix}{gripper}_{k}.png", viz.hstack([rgb, a, b])))
    finally:
        model.train(was_training)
    return paths


def _denormalise(x: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    import cv2

    from vpec_vpecnet.preprocess import IMAGENET_MEAN, IMAGENET_STD

    rgb = (x.transpose(1, 2, 0) * IMAGENET_STD + IMAGENET_MEAN) * 255.0
    img = np.clip(rgb, 0, 255).astype(np.uint8)
    return np.ascontiguousarray(cv2.resize(img, size, interpolation=cv2.INTER_LINEAR))
