"""``vpec train``, ``vpec evaluate``, ``vpec estimate`` and ``vpec export``."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vpec_skills.cli.base import Command, add_json_flag, emit_json
from vpec_skills.errors import InvalidInputError
from vpec_skills.types import GRIPPERS, Frame, PressureImage
from vpec_skills.utils import progress
from vpec_vpecnet.heldout import (
    FRESH_FRAMES,
    FRESH_SEED,
    FRESH_SEQUENCES,
    dataset_source,
    fresh_heldout,
    fresh_layout,
)

VIEWS = ("rig", "unseen", "loo")
"""What ``vpec evaluate --views`` evaluates on."""


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 240x192, got {text!r}") from None
    return w, h


class TrainCommand(Command):
    """Train VPEC-Net on VPEC sequences (9-class cross-entropy, Adam 1e-3 -> 1e-4)."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("data", nargs="+", help="campaign folders from `vpec data synth`")
        parser.add_argument("--out", required=True, help="run folder (checkpoints, log)")
        parser.add_argument("--gripper", choices=GRIPPERS, help="default: the sequences' own")
        parser.add_argument("--variant", choices=("light", "full"), default="light")
        parser.add_argument("--steps", type=int, default=2000)
        parser.add_argument("--batch-size", type=int, default=8)
        parser.add_argument("--lr", type=float, default=1e-3)
        parser.add_argument("--val-every", type=int, default=500)
        parser.add_argument("--val-frames", type=int, default=200)
        parser.add_argument("--ckpt-every", type=int, default=200)
        parser.add_argument("--resume", action="store_true", help="continue from OUT/last.pt")
        parser.add_argument("--device", help="cpu, cuda, cuda:1 (default: CUDA when present)")
        parser.add_argument("--threads", type=int, help="torch CPU threads")
        parser.add_argument("--workers", type=int, default=0, help="data-loading processes")
        parser.add_argument("--seed", type=int, default=0)
        parser.add_argument("--no-augment", action="store_true")
        parser.add_argument("--input-size", type=_size, help="light variant input, e.g. 240x192")
        parser.add_argument("--fine-channels", type=int, help="light variant: width of the "
                            "block that brings logits to 1/2 resolution (0: the 1/4 layout)")
        parser.add_argument("--patch", type=_size, help="train on WxH windows of each crop "
                            "(e.g. 128x96: a cheaper step on a CPU)")
        parser.add_argument("--patch-contact", type=float, default=0.7,
                            help="probability that a window is centred near contact (in a "
                            "frame without contact: near a recorded fingertip)")
        parser.add_argument("--nonzero-weight", type=float, default=1.0,
                            help="loss weight of the pressure classes 1-8 against class 0")
        parser.add_argument("--magnitude-weight", type=float, default=0.0,
                            help="weight of the ordinal magnitude loss on pressed pixels "
                            "(expected vs true log2 pressure) beside the cross-entropy")
        parser.add_argument("--frame-weight", type=float, default=0.0,
                            help="weight of the per-frame contact loss (each frame's surest "
                            "pixel: pressed in a contact frame, not pressed in an empty one)")
        parser.add_argument("--force-weight", type=float, default=0.0,
                            help="weight of the force loss: the force the map integrates to "
                            "(expected pressure x pixel area) against the crop's true force")
        parser.add_argument("--hard-weight", type=float, default=1.0,
                            help="draw the hard frames (contacts under 1 N, hovers within 4 mm "
                            "of the surface) this many times as often (default 1: uniform)")
        parser.add_argument("--val-magnitude", choices=("class", "geometric"), default="class",
                            help="magnitude rule validation decodes with to pick best.pt "
                            "(geometric: the size a magnitude-trained model reads)")
        parser.add_argument("--model-out", help="also write the deployable model here")
        parser.add_argument("--init", help="start from this checkpoint's weights (fresh "
                            "optimiser and schedule), e.g. a bundled model or an earlier run")
        parser.add_argument("--time-limit", type=float, help="stop after this many seconds")
        parser.add_argument("--cameras", type=int, nargs="+", metavar="K",
                            help="train on these cameras of each sequence only (e.g. 0 1 2: "
                            "`vpec evaluate --views loo` then tests on camera 3)")
        add_json_flag(parser)

    def run(self, args: argparse.Namespace) -> int:
        from vpec_vpecnet.train import TrainConfig, train

        cfg = TrainConfig(
            data=list(args.data), out=args.out, gripper=args.gripper, variant=args.variant,
            steps=args.steps, batch_size=args.batch_size, lr=args.lr, val_every=args.val_every,
            val_frames=args.val_frames, ckpt_every=args.ckpt_every, resume=args.resume,
            device=args.device, threads=args.threads, workers=args.workers, seed=args.seed,
            augment=not args.no_augment, input_size=args.input_size, patch=args.patch,
            fine_channels=args.fine_channels,
            nonzero_weight=args.nonzero_weight, patch_contact=args.patch_contact,
            magnitude_weight=args.magnitude_weight, frame_weight=args.frame_weight,
            force_weight=args.force_weight, hard_weight=args.hard_weight,
            val_magnitude=args.val_magnitude,
            model_out=args.model_out, init=args.init,
            time_limit_s=args.time_limit, show_progress=not args.json,
            cameras=args.cameras,
        )
        summary = train(cfg)
        if args.json:
            emit_json(summary)
        else:
            print(f"trained {summary['steps']} steps: loss {summary['first_loss']:.4f} -> "
                  f"{summary['final_loss']:.4f}; model {summary.get('model')}")
            if summary.get("val"):
                v = summary["val"]
                print(f"held-out: temporal accuracy {100 * v['temporal_accuracy']:.1f}%, "
                      f"contact IoU {100 * v['contact_iou']:.1f}%, volumetric IoU "
                      f"{100 * v['volumetric_iou']:.1f}%, MAE {v['mae_pa']:.1f} Pa")
            if summary.get("best"):
                b = summary["best"]
                print(f"best validation at step {b['step']} (contact IoU "
                      f"{100 * b['val']['contact_iou']:.1f}%): {b['path']}")
        return 0


class EvaluateCommand(Command):
    """The paper's metrics per gripper on held-out sequences (default: bundled models, new frames).

    With no arguments, every bundled model is evaluated on freshly simulated held-out sequences.
    """

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--model", action="append", help="checkpoint path or gripper name "
                            "(repeatable; default: every bundled model)")
        parser.add_argument("--variant", choices=("light", "full"), default="light")
        parser.add_argument("--data", action="append", help="campaign folder: its test split "
                            "is evaluated (default: freshly generated held-out sim frames)")
        parser.add_argument("--gripper", choices=GRIPPERS)
        parser.add_argument("--frames", type=int, default=FRESH_FRAMES,
                            help="frames per gripper at most")
        parser.add_argument("--sequences", type=int, help="fresh sequences per gripper "
                            f"(default {FRESH_SEQUENCES}: every action at every force level "
                            "and speed)")
        parser.add_argument("--seed", type=int, help=f"seed of fresh frames (default {FRESH_SEED})")
        with contextlib.suppress(InvalidInputError):  # no data set source: only --data works
            dataset_source().add_arguments(parser)
        parser.add_argument("--views", choices=VIEWS, default="rig", help="rig: the rig's four "
                            "cameras and the source's look (default); unseen: camera poses, "
                            "table looks and imaging that no training draw uses; loo: each "
                            "rig camera on its own, the ones a model was not trained on "
                            "(`vpec train --cameras`) marked left out")
        parser.add_argument("--figures", help="also write overlay pictures (truth | estimate) "
                            "of a few pressed frames into this folder")
        parser.add_argument("--decode", default="auto", help="auto (the checkpoint's tuned "
                            "contact probability, else argmax), argmax, or a probability")
        parser.add_argument("--magnitude", default="auto", help="auto (the checkpoint's tuned "
                            "rule, else class), class (VPEC), or geometric")
        parser.add_argument("--frame-gate", default="auto", help="auto (the checkpoint's tuned "
                            "frame gate, else none), none, or a probability: a frame with no "
                            "pixel that sure of contact reads empty")
        parser.add_argument("--tta", default="auto", help="test-time augmentation: auto (the "
                            "one the checkpoint was tuned with, else none), none, or flip "
                            "(average with the left-right mirror: the network runs twice)")
        parser.add_argument("--by-force", action="store_true", help="also count, per band of "
                            "the sensor's true force, the contact frames read empty, and the "
                            "empty frames read pressed")
        parser.add_argument("--force-mae", action="store_true", help="also run the estimator "
                            "as on a robot (crop, decoding, force calibration) on the frames "
                            "whose true force is 1-6 N, and give its total force's mean "
                            "absolute error and bias against the sensor's")
        parser.add_argument("--per-data", action="store_true", help="with several --data, "
                            "also evaluate each campaign on its own (--frames caps each) and give "
                            "their mean: figures move by points from one held-out draw to the "
                            "next, which the pooled figure hides")
        parser.add_argument("--tune-decode", metavar="OUT", help="pick the contact probability, "
                            "magnitude rule and frame gate that decode the one --model best on "
                            "the --data test split and write the checkpoint with them to OUT")
        parser.add_argument("--device")
        add_json_flag(parser)

    def run(self, args: argparse.Namespace) -> int:
        from vpec_vpecnet.checkpoint import bundled_path
        from vpec_vpecnet.estimator import pick_device

        models = args.model or [g for g in GRIPPERS if bundled_path(g, args.variant).is_file()]
        if not models:
            raise InvalidInputError("no bundled models and no --model given")
        device = pick_device(args.device)
        look = _fresh_look(args)
        if args.tune_decode:
            return self._tune(args)
        if args.per_data and not (args.data and len(args.data) > 1):
            raise InvalidInputError("--per-data needs two or more --data campaigns")
        sequences = args.sequences if args.sequences is not None else FRESH_SEQUENCES
        seed = args.seed if args.seed is not None else FRESH_SEED
        if sequences < 1:
            raise InvalidInputError(f"--sequences must be at least 1, got {sequences}")
        rows: dict[str, dict[str, Any]] = {}
        with tempfile.TemporaryDirectory(prefix="vpec-eval-") as tmp:
            draw = _FreshDraw(Path(tmp), sequences, seed, look)
            for spec in models:
                rows.update(_evaluate_model(args, spec, device, draw, rows))
        _print_rows(args, rows)
        return 0

    def _tune(self, args: argparse.Namespace) -> int:
        from vpec_vpecnet.checkpoint import atomic_save, load_model, model_path
        from vpec_vpecnet.dataset import split_sequences
        from vpec_vpecnet.decode import DECODE_KEY, TTA_FLIP, TTA_NONE, describe, resolve_tta
        from vpec_vpecnet.estimator import pick_device
        from vpec_vpecnet.evaluate import eval_dataset, tune_decode

        if not args.data or not args.model or len(args.model) != 1:
            raise InvalidInputError("--tune-decode needs exactly one --model and the --data "
                                    "campaigns whose test split it tunes on")
        path = model_path(args.model[0], args.variant)
        model, ck = load_model(path)
        model.to(pick_device(args.device))
        model.flip_average = resolve_tta(args.tta, ck)
        gripper = args.gripper or ck.get("gripper")
        if gripper is None:
            raise InvalidInputError(f"{path} does not say its gripper; pass --gripper")
        seqs = [s for d in args.data for s in split_sequences(d, "test", gripper)]
        if not seqs:
            raise InvalidInputError(f"no {gripper} test sequences in {', '.join(args.data)}")
        ds = eval_dataset(seqs, model, gripper)
        res = tune_decode(model, ds, gripper, max_frames=args.frames, show_progress=not args.json)
        doc = {k: v for k, v in ck.items() if k != "path"}
        doc[DECODE_KEY] = {
            "contact_probability": res["contact_probability"], "magnitude": res["magnitude"],
            "frame_probability": res["frame_probability"],
            "tta": TTA_FLIP if model.flip_average else TTA_NONE,
            "score": res["score"], "metrics": res["metrics"],
            "frames": int(res["metrics"]["frames"]), "frames_available": len(ds),
            "sequences": len(seqs), "data": [str(d) for d in args.data],
        }
        out = atomic_save(doc, args.tune_decode)
        summary = {**res, "decode": describe(res["contact_probability"], res["magnitude"],
                                             res["frame_probability"], model.flip_average),
                   "model": str(path), "frames": doc[DECODE_KEY]["frames"],
                   "frames_available": len(ds), "out": str(out), "gripper": gripper}
        if args.json:
            emit_json(summary)
        else:
            for rule, m in res["scan"].items():
                print(f"{rule:>56}  temporal {100 * m['temporal_accuracy']:5.1f}%  contact IoU "
                      f"{100 * m['contact_iou']:5.1f}%  volumetric IoU "
                      f"{100 * m['volumetric_iou']:5.1f}%")
            used = summary["frames"]
            capped = f" (--frames {args.frames} caps it)" if used < len(ds) else ""
            print(f"chosen: {summary['decode']} (mean {100 * res['score']:.1f}%) on {used:,} of "
                  f"{len(ds):,} test frames{capped}; wrote {out}")
        return 0


def _fresh_look(args: argparse.Namespace) -> dict[str, Any]:
    """The data set source's settings for fresh frames; refuses fresh-frame flags beside
    ``--data`` or ``--tune-decode``, which use a campaign's own test split."""
    look: dict[str, Any] = {}
    fresh_flags = [f for f, v in (("--sequences", args.sequences), ("--seed", args.seed))
                   if v is not None]
    if getattr(args, "views", "rig") == "unseen":
        fresh_flags.append("--views unseen")
        look = dataset_source().view_options("unseen", args)
        fresh_flags += dataset_source().given_flags(args)
    else:
        with contextlib.suppress(InvalidInputError):
            src = dataset_source()
            look = src.options(args)
            fresh_flags += src.given_flags(args)
    if (args.data or args.tune_decode) and fresh_flags:
        raise InvalidInputError(
            f"{', '.join(fresh_flags)} shape freshly generated frames and would be ignored "
            "with --data or --tune-decode, which use a campaign's own test split; drop one "
            "or the other"
        )
    return look


@dataclass
class _FreshDraw:
    """Fresh held-out frames, drawn once per gripper into a temporary folder."""

    root: Path
    sequences: int
    seed: int
    look: dict[str, Any]
    drawn: dict[str, Path] = field(default_factory=dict)

    def sequences_of(self, gripper: str, frames: int) -> list[Path]:
        """The test sequences of ``gripper``, recording them on first use."""
        from vpec_vpecnet.dataset import split_sequences

        if gripper not in self.drawn:
            per, stride = fresh_layout(frames, self.sequences)
            self.drawn[gripper] = fresh_heldout(
                gripper, self.root / gripper, self.sequences, per, self.seed, stride=stride,
                workers=min(4, os.cpu_count() or 1), **self.look)
        return split_sequences(self.drawn[gripper], "test", gripper)


def _evaluate_model(args: argparse.Namespace, spec: str, device: Any, draw: _FreshDraw,
                    rows: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The rows of one ``--model``: its figures (and with ``--per-data``, each campaign's and
    their mean); ``rows`` are those so far, to keep keys apart."""
    from vpec_vpecnet.checkpoint import load_model, model_path
    from vpec_vpecnet.dataset import split_sequences
    from vpec_vpecnet.decode import resolve, resolve_gate, resolve_magnitude, resolve_tta
    from vpec_vpecnet.evaluate import eval_dataset, save_figures

    path = model_path(spec, args.variant)
    exported = path.suffix.lower() == ".onnx"
    model, ck = _model_to_evaluate(path, device) if exported else load_model(path)
    model.to(device)
    model.flip_average = resolve_tta(args.tta, ck)
    gripper = args.gripper or ck.get("gripper") or (spec if spec in GRIPPERS else None)
    if gripper is None:
        raise InvalidInputError(f"{path} does not say its gripper; pass --gripper")
    if args.data:
        seqs = [s for d in args.data for s in split_sequences(d, "test", gripper)]
    else:
        seqs = draw.sequences_of(gripper, args.frames)
    rule = resolve(args.decode, ck)
    mag = resolve_magnitude(args.magnitude, ck)
    gate = resolve_gate(args.frame_gate, ck)
    kw: dict[str, Any] = dict(max_frames=args.frames, device=device,
                              show_progress=not args.json, decode=rule,
                              magnitude=mag, frame_gate=gate)
    key = gripper if gripper not in rows else f"{gripper} ({path.name})"
    out = {key: _result_row(model, gripper, path, seqs, kw, args.by_force)}
    out[key]["views"] = args.views
    if args.force_mae:
        out[key].update(_force_mae(args, path, gripper, seqs, device))
    if args.views == "loo":
        out.update(_loo_rows(model, gripper, path, seqs, kw, args.by_force, ck, key))
    if args.figures:
        save_figures(model, eval_dataset(seqs, model, gripper), gripper,
                     args.figures, decode=rule, magnitude=mag, frame_gate=gate)
    if args.per_data:
        parts = {d: _result_row(model, gripper, path, split_sequences(d, "test", gripper), kw,
                                args.by_force) for d in args.data}
        out.update({f"{key} [{d}]": r for d, r in parts.items()})
        mean = {m: float(np.mean([r[m] for r in parts.values()]))
                for m in ("temporal_accuracy", "contact_iou", "volumetric_iou", "mae_pa")}
        mean["frames"] = float(sum(r["frames"] for r in parts.values()))
        out[f"{key} (mean of {len(parts)})"] = _result_row(
            model, gripper, path, seqs, kw, False, mean)
    return out


def _force_mae(args: argparse.Namespace, path: Path, gripper: str, seqs: list[Any],
               device: Any) -> dict[str, float]:
    """:func:`vpec_vpecnet.evaluate.force_error` of the model as ``vpec estimate`` runs it."""
    from vpec_vpecnet.estimator import VpecNetEstimator
    from vpec_vpecnet.evaluate import force_error

    est = VpecNetEstimator(str(path), variant=args.variant, gripper=gripper, device=device,
                           decode=args.decode, magnitude=args.magnitude,
                           frame_gate=args.frame_gate, tta=args.tta)
    return force_error(est.estimate, seqs, max_frames=args.frames)


def _loo_rows(model: Any, gripper: str, path: Path, seqs: list[Any], kw: dict[str, Any],
              by_force: bool, ck: dict[str, Any], key: str) -> dict[str, dict[str, Any]]:
    """One row per camera of the sequences; each says whether the model trained on that
    camera (a checkpoint without ``train_cameras`` trained on all of them)."""
    from vpec_skills.data.sequence import SequenceReader

    trained = ck.get("train_cameras")
    n = SequenceReader(seqs[0]).num_cameras
    out = {}
    for c in range(n):
        row = _result_row(model, gripper, path, seqs, kw, by_force, cameras=[c])
        row.update(views="loo", camera=c, left_out=trained is not None and c not in trained)
        tag = "left out" if row["left_out"] else "seen in training"
        out[f"{key} [cam{c}, {tag}]"] = row
    return out


def _model_to_evaluate(path: Path, device: Any) -> tuple[Any, dict[str, Any]]:
    """An exported ``.onnx`` model (float or int8) on its ONNX backend, and its entries."""
    from vpec_vpecnet.onnx_export import read_onnx
    from vpec_vpecnet.runtime import ExportedModel

    if str(device) != "cpu":
        raise InvalidInputError(f"{path.name} is an ONNX model and runs on the CPU; "
                                "pass --device cpu")
    data, meta = read_onnx(path)
    return ExportedModel(data, meta), meta


def _print_rows(args: argparse.Namespace, rows: dict[str, dict[str, Any]]) -> None:
    """The evaluation's table (or JSON), and each row's errors by force when asked."""
    from vpec_vpecnet.evaluate import format_by_force, format_table

    if args.json:
        emit_json(rows)
        return
    print(format_table(rows))
    for key, row in rows.items():
        if "force_mae_n" in row:
            print(f"{key}: force MAE {row['force_mae_n']:.2f} N, bias {row['force_bias_n']:+.2f} "
                  f"N on {int(row['force_frames'])} frames with 1-6 N true")
        if "by_force" in row:
            print(f"\n{key}: temporal accuracy's errors by the sensor's true force")
            print(format_by_force(row["by_force"]))


def _result_row(
    model: Any,
    gripper: str,
    path: Path,
    sequences: list[Any],
    kw: dict[str, Any],
    by_force: bool,
    metrics: dict[str, Any] | None = None,
    cameras: list[int] | None = None,
) -> dict[str, Any]:
    """One row of ``vpec evaluate``: the metrics of ``sequences`` (those of ``cameras``, default
    all; or the given ``metrics``, a mean of rows) beside the paper's Table I."""
    from vpec_vpecnet.decode import describe
    from vpec_vpecnet.evaluate import (
        PAPER_TABLE_I,
        eval_dataset,
        evaluate_by_force,
        evaluate_model,
        meets_table_i,
    )

    bands: list[dict[str, Any]] | None = None
    if metrics is None:
        ds = eval_dataset(sequences, model, gripper, cameras=cameras)
        if by_force:
            metrics, bands = evaluate_by_force(model, ds, gripper, **kw)
        else:
            metrics = evaluate_model(model, ds, gripper, **kw)
    row = {**metrics, "gripper": gripper, "model": str(path), "sequences": len(sequences),
           "decode": describe(kw["decode"], kw["magnitude"], kw["frame_gate"],
                              model.flip_average),
           "paper": PAPER_TABLE_I[gripper], "meets_paper": meets_table_i(metrics, gripper)}
    if bands is not None:
        row["by_force"] = bands
    return row


def _overlay(frame: Frame, pimg: PressureImage) -> np.ndarray:
    from vpec_skills import viz
    from vpec_skills.pressure import find_peaks

    img = viz.overlay(frame.image, pimg.pressure)
    peaks = find_peaks(pimg.pressure)
    if len(peaks):
        img = viz.draw_markers(img, peaks[:, :2])
    return viz.put_text(img, f"{pimg.force:.2f} N", (8, 20))


def _record(pimg: PressureImage) -> dict[str, Any]:
    from vpec_skills.pressure import centre_of_pressure, contact_mask, find_peaks

    return {
        "timestamp": pimg.timestamp,
        "camera": pimg.camera,
        "force_n": pimg.force,
        "max_pressure_pa": float(pimg.pressure.max()),
        "contact_pixels": int(contact_mask(pimg.pressure).sum()),
        "cop_px": centre_of_pressure(pimg.pressure, pimg.pixel_area),
        "peaks_px": find_peaks(pimg.pressure)[:, :2].tolist(),
    }


class EstimateCommand(Command):
    """Estimate pressure on an image, a video or a live camera; write overlays and JSON."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("source", nargs="?", help="an image or a video file")
        parser.add_argument("--camera", help="a camera plugin name (e.g. sim, opencv)")
        parser.add_argument("--calibration", help="calibration JSON (`vpec calibrate`) or a VPEC "
                            "sequence folder; needed for images and videos")
        parser.add_argument("--model", default="tendon", help="gripper name or checkpoint path")
        parser.add_argument("--variant", choices=("light", "full"), default="light")
        parser.add_argument("--gripper", choices=GRIPPERS)
        parser.add_argument("--scene", help="sim scene, for --camera sim")
        parser.add_argument("--frames", type=int, default=30, help="frames from a camera/video")
        parser.add_argument("--out", default="estimate-out", help="output folder")
        parser.add_argument("--decode", default="auto", help="auto (the checkpoint's tuned "
                            "contact probability, else argmax), argmax, or a probability")
        parser.add_argument("--magnitude", default="auto", help="auto (the checkpoint's tuned "
                            "rule, else class), class (VPEC), or geometric")
        parser.add_argument("--frame-gate", default="auto", help="auto (the checkpoint's tuned "
                            "frame gate, else none), none, or a probability: a frame with no "
                            "pixel that sure of contact reads empty")
        parser.add_argument("--tta", default="auto", help="test-time augmentation: auto (the "
                            "one the checkpoint was tuned with, else none), none, or flip "
                            "(average with the left-right mirror: the network runs twice)")
        parser.add_argument("--device")
        parser.add_argument("--backend", default="auto", help="where the network runs: auto "
                            "(the fastest installed), torch, onnxruntime or openvino")
        add_json_flag(parser)

    def _frames(self, args: argparse.Namespace) -> tuple[list[Frame], float]:
        from vpec_skills.calibration import attach, load_calibration

        cal = load_calibration(args.calibration) if args.calibration else None
        if args.camera:
            return self._camera_frames(args, cal), 30.0
        if not args.source:
            raise InvalidInputError("give an IMAGE or VIDEO path, or --camera NAME")
        import cv2

        src = Path(args.source)
        if not src.is_file():
            raise InvalidInputError(f"{src} does not exist")
        if cal is None:
            raise InvalidInputError(
                "an image or video needs --calibration (the camera's surface homography)"
            )
        img = cv2.imread(str(src), cv2.IMREAD_COLOR)
        if img is not None:
            rgb = np.ascontiguousarray(img[..., ::-1], dtype=np.uint8)
            return [attach(Frame(rgb, 0.0, camera=src.stem), cal)], 1.0
        cap = cv2.VideoCapture(str(src))
        if not cap.isOpened():
            raise InvalidInputError(f"{src} is neither an image nor a video OpenCV can read")
        fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
        frames: list[Frame] = []
        while len(frames) < args.frames:
            ok, bgr = cap.read()
            if not ok:
                break
            rgb = np.ascontiguousarray(bgr[..., ::-1], dtype=np.uint8)
            frames.append(attach(Frame(rgb, len(frames) / fps, camera=src.stem), cal))
        cap.release()
        return frames, float(fps)

    def _camera_frames(self, args: argparse.Namespace, cal: Any) -> list[Frame]:
        from vpec_skills.calibration import attach
        from vpec_skills.registry import load_camera, load_driver

        opts: dict[str, Any] = {}
        driver = None
        if args.camera == "sim":
            driver = load_driver("sim", scene=args.scene or f"{args.gripper or 'tendon'}_sensor")
            driver.connect()
            opts["driver"] = driver
        frames: list[Frame] = []
        try:
            with load_camera(args.camera, **opts) as cam:
                for _ in range(args.frames):
                    f = cam.read()
                    frames.append(attach(f, cal) if cal is not None else f)
        finally:
            if driver is not None:
                driver.close()
        return frames

    def run(self, args: argparse.Namespace) -> int:
        from vpec_skills import viz
        from vpec_vpecnet.estimator import VpecNetEstimator

        est = VpecNetEstimator(args.model, variant=args.variant, gripper=args.gripper,
                               device=args.device, decode=args.decode,
                               magnitude=args.magnitude, frame_gate=args.frame_gate,
                               tta=args.tta, backend=args.backend)
        frames, fps = self._frames(args)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        records = []
        video = viz.VideoWriter(out / "overlay.mp4", fps=fps) if len(frames) > 1 else None
        try:
            for i, f in enumerate(progress(frames, desc="estimate", unit="frame",
                                           disable=True if args.json else None)):
                pimg = est.estimate(f)
                img = _overlay(f, pimg)
                if video is not None:
                    video.write(img)
                if video is None or i == 0:
                    viz.save_png(out / f"overlay_{i:05d}.png", img)
                records.append(_record(pimg))
        finally:
            if video is not None:
                video.close()
        doc = {"model": str(est.path), "gripper": est.gripper, "variant": est.variant,
               "decode": est.decoding, "backend": est.backend, "frames": records}
        (out / "estimate.json").write_text(json.dumps(doc, indent=2))
        if args.json:
            emit_json(doc)
        else:
            forces = [r["force_n"] for r in records]
            print(f"{len(records)} frame(s): force {min(forces):.2f}..{max(forces):.2f} N; "
                  f"overlays and estimate.json in {out}", file=sys.stdout)
        return 0


EXPORT_FORMATS = ("onnx",)


class ExportCommand(Command):
    """Export a model (bundled, checkpoint or VPEC's released state dict) to ONNX, with its
    decoding, crop size and force calibration in the file's metadata."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("format", choices=EXPORT_FORMATS)
        parser.add_argument("--model", default="tendon", help="gripper name (the bundled "
                            "model) or checkpoint path")
        parser.add_argument("--variant", choices=("light", "full"), default="light",
                            help="with a gripper name: which bundled model")
        parser.add_argument("--gripper", choices=GRIPPERS,
                            help="the gripper, where the checkpoint does not say")
        parser.add_argument("--force-calibration", default="auto", help="the force calibration "
                            "to carry: auto (the checkpoint's), none, or a calibration JSON")
        parser.add_argument("--out", required=True, help="the .onnx file to write")
        parser.add_argument("--int8", action="store_true", help="quantise to int8 (ONNX "
                            "Runtime's static quantisation) on frames of --calibration; judge "
                            "the result with `vpec evaluate --model OUT` before using it")
        parser.add_argument("--calibration", action="append", metavar="CAMPAIGN",
                            help="with --int8: campaign folder (`vpec data synth`) whose train "
                            "split gives the calibration frames (repeatable)")
        parser.add_argument("--calibration-frames", type=int, default=64,
                            help="with --int8: frames to calibrate on (default 64)")
        parser.add_argument("--full-range", action="store_true", help="with --int8: 8-bit "
                            "weights (default 7: CPUs without VNNI can saturate on 8)")
        add_json_flag(parser)

    def run(self, args: argparse.Namespace) -> int:
        import numpy as np

        from vpec_skills.errors import InvalidInputError
        from vpec_vpecnet.estimator import VpecNetEstimator
        from vpec_vpecnet.onnx_export import model_bytes, write_model
        from vpec_vpecnet.quantize import FLOAT32, INT8, calibration_crops, quantize_int8
        from vpec_vpecnet.runtime import ONNXRUNTIME, TORCH, installed_backends

        out = Path(args.out)
        if out.suffix.lower() != ".onnx":
            raise InvalidInputError(f"--out must end in .onnx, got {out}")
        if args.int8 and not args.calibration:
            raise InvalidInputError("--int8 needs --calibration CAMPAIGN: frames of the gripper "
                                    "to set the int8 ranges from")
        if (args.calibration or args.full_range) and not args.int8:
            raise InvalidInputError("--calibration and --full-range only apply with --int8")
        ref = VpecNetEstimator(args.model, variant=args.variant, gripper=args.gripper,
                               device="cpu", backend=TORCH, tta="none",
                               force_calibration=args.force_calibration)
        assert ref.net is not None
        ck = {k: v for k, v in ref.checkpoint.items() if k != "force_calibration"}
        ck["gripper"] = ref.gripper
        if ref.force_calibration is not None:
            ck["force_calibration"] = ref.force_calibration.to_dict()
        data = model_bytes(ref.net, ck)
        crops = None
        if args.int8:
            crops = calibration_crops(args.calibration, ref.gripper, ref.input_size,
                                      args.calibration_frames, show_progress=not args.json)
            data = quantize_int8(data, crops, reduce_range=not args.full_range)
        write_model(data, out)
        doc: dict[str, Any] = {
            "out": str(out), "model": str(ref.path), "gripper": ref.gripper,
            "variant": ref.variant, "input_size": list(ref.input_size),
            "decoding": ref.decoding, "bytes": out.stat().st_size,
            "force_calibration": ref.force_calibration is not None,
            "precision": INT8 if args.int8 else FLOAT32,
        }
        if ONNXRUNTIME in installed_backends():
            onnx = VpecNetEstimator(str(out), device="cpu", backend=ONNXRUNTIME, tta="none")
            if crops is None:
                w, h = ref.input_size
                x = np.random.default_rng(0).standard_normal((1, 3, h, w)).astype(np.float32)
                doc["max_abs_logit_difference"] = float(
                    np.abs(onnx.network(x) - ref.network(x)).max())
            else:
                x = crops[: min(8, len(crops))]
                doc["calibration_frames"] = len(crops)
                doc["class_agreement"] = float(
                    (onnx.network(x).argmax(1) == ref.network(x).argmax(1)).mean())
        if args.json:
            emit_json(doc)
        else:
            check = doc.get("max_abs_logit_difference")
            agree = doc.get("class_agreement")
            print(f"wrote {out} ({doc['bytes'] / 1e6:.1f} MB): {doc['variant']} {doc['gripper']} "
                  f"model, {doc['precision']}, {doc['input_size'][0]}x{doc['input_size'][1]}, "
                  f"{doc['decoding']}, force calibration "
                  f"{'kept' if doc['force_calibration'] else 'none'}"
                  + ("" if check is None else f"; ONNX Runtime vs torch logits {check:.1e}")
                  + ("" if agree is None else f"; same class as float32 on {100 * agree:.2f} % "
                     f"of the pixels of {min(8, doc['calibration_frames'])} calibration frames"))
        return 0
