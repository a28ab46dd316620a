"""The ``vpecnet`` estimator: VPEC-Net on one RGB frame -> a frame-aligned PressureImage."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import torch

from vpec_skills.errors import CheckpointError, InvalidInputError
from vpec_skills.force_calibration import ForceCalibration
from vpec_skills.interfaces import PressureEstimator
from vpec_skills.pressure import class_values, pixel_area_map
from vpec_skills.types import GRIPPERS, FloatArray, Frame, PressureImage, check_gripper
from vpec_vpecnet.checkpoint import bundled_path, load_model, read_checkpoint
from vpec_vpecnet.decode import (
    AUTO,
    describe,
    resolve,
    resolve_gate,
    resolve_magnitude,
    resolve_tta,
)
from vpec_vpecnet.fastdecode import decode_batch
from vpec_vpecnet.model import FPN, VARIANTS, build_model, fuse_batchnorm
from vpec_vpecnet.onnx_export import cached_export, export_bytes, read_onnx
from vpec_vpecnet.preprocess import Crop, crop_image, frame_crop, normalise, uncrop
from vpec_vpecnet.quantize import precision
from vpec_vpecnet.runtime import AUTO as AUTO_BACKEND
from vpec_vpecnet.runtime import (
    ONNX_BACKENDS,
    TORCH,
    Network,
    TorchNetwork,
    choose_backend,
    fastest,
    installed_backends,
    onnx_network,
    timed_choice,
)

UNTRAINED = "untrained"
"""Model name for an untrained network of the chosen variant: for timing only, its output
is meaningless."""


def _gripper_from_name(path: Path) -> str | None:
    name = path.name.lower()
    if "stretch" in name or "tendon" in name:
        return "tendon"
    if "soft" in name or "pneumatic" in name:
        return "pneumatic"
    return None


def resolve_calibration(
    spec: str | os.PathLike[str], checkpoint: dict[str, Any], path: Path
) -> ForceCalibration | None:
    """The force calibration ``spec`` names: the checkpoint's ("auto"), none, or a JSON file."""
    if str(spec) == AUTO:
        doc = checkpoint.get("force_calibration")
        return None if doc is None else ForceCalibration.from_dict(
            doc, f"the force calibration in {path}")
    if str(spec) == "none":
        return None
    file = Path(spec).expanduser()
    try:
        doc = json.loads(file.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise InvalidInputError(f"cannot read force calibration {file}: {exc}") from exc
    return ForceCalibration.from_dict(doc.get("calibration", doc) if isinstance(doc, dict)
                                      else doc, str(file))


def pick_device(device: str | torch.device | None = None) -> torch.device:
    """CUDA when present (or asked for), else CPU."""
    if device is None:
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    dev = torch.device(device)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise InvalidInputError(f"device {device!r} asked for, but CUDA is not available here")
    return dev


class VpecNetEstimator(PressureEstimator):
    """VPEC-Net: per-pixel pressure of a soft gripper on a surface from one RGB image.

    Args:
        model: a bundled model by gripper name ("tendon", "pneumatic"), a checkpoint path
            (ours, or one of VPEC's released state dicts such as ``stretch_nopinch_59.pt``), an
            ``.onnx`` file from ``vpec export onnx``, or ``"untrained"`` (random weights of
            ``variant``; for benchmarks only).
        variant: "light" (bundled, real-time on a CPU) or "full" (the paper's network); only
            used with a bundled name.
        device: torch device; default CUDA when present, else CPU.
        gripper: the gripper whose pressure bins decode the classes; default from the checkpoint
            or the model name.
        batch_size: frames per forward pass in :meth:`estimate_batch`.
        threads: torch CPU threads to use, when given.
        decode: how logits become classes (:mod:`vpec_vpecnet.decode`): "auto" (the
            checkpoint's tuned contact probability, else VPEC's argmax), "argmax", or a
            contact probability in (0, 1).
        magnitude: how a pressed pixel's pressure is read: "auto" (the checkpoint's tuned
            rule, else VPEC's "class"), "class" or "geometric".
        frame_gate: the frame gate (:mod:`vpec_vpecnet.decode`): "auto" (the checkpoint's
            tuned gate, else none), "none", or a contact probability in (0, 1).
        tta: test-time augmentation: "auto" (the one the checkpoint was tuned with, else
            none), "none", or "flip" (average with the left-right mirror; the network runs twice).
        force_calibration: the force calibration (:mod:`vpec_skills.force_calibration`)
            applied to every estimate: "auto" (the checkpoint's, else none), "none", or a
            calibration JSON written by ``vpec calibrate force``.
        backend: where the network runs (:mod:`vpec_vpecnet.runtime`): "auto" (the fastest
            installed; torch on a GPU), "torch", "onnxruntime" or "openvino". An ``.onnx``
            model needs one of the last two. :attr:`backend` says which one runs, and
            :attr:`precision` the model's arithmetic ("float32", or "int8" for a model from
            ``vpec export onnx --int8``).
    """

    def __init__(
        self,
        model: str | os.PathLike[str] = "tendon",
        variant: str = "light",
        device: str | torch.device | None = None,
        gripper: str | None = None,
        batch_size: int = 8,
        threads: int | None = None,
        decode: str | float = AUTO,
        magnitude: str = AUTO,
        frame_gate: str | float = AUTO,
        tta: str = AUTO,
        force_calibration: str | os.PathLike[str] = AUTO,
        backend: str = AUTO_BACKEND,
    ) -> None:
        if variant not in VARIANTS:
            raise InvalidInputError(f"unknown variant {variant!r}; variants: {', '.join(VARIANTS)}")
        name = str(model)
        if name == UNTRAINED:
            if threads is not None:
                torch.set_num_threads(int(threads))
            net = build_model(variant)
            self._setup(net, gripper or "tendon", device, batch_size, Path(UNTRAINED), {}, decode,
                        magnitude, frame_gate, tta, force_calibration, backend, threads)
            return
        if name in GRIPPERS:
            path = bundled_path(name, variant)
            if not path.is_file():
                raise CheckpointError(
                    f"no bundled {variant} model for the {name} gripper ({path} is missing); "
                    "train one with `vpec train` or pass a checkpoint path"
                )
            default_gripper: str | None = name
        else:
            path = Path(name).expanduser()
            default_gripper = _gripper_from_name(path)
        if threads is not None:
            torch.set_num_threads(int(threads))
        onnx: bytes | None = None
        if path.suffix.lower() == ".onnx":
            onnx, ck = read_onnx(path)
            loaded: FPN | None = None
        else:
            loaded, ck = load_model(path)
        g = gripper or ck.get("gripper") or default_gripper
        if g is None:
            raise InvalidInputError(
                f"cannot tell which gripper {path.name} is for; pass gripper='tendon' or "
                "'pneumatic'"
            )
        self._setup(loaded, g, device, batch_size, path, ck, decode, magnitude, frame_gate, tta,
                    force_calibration, backend, threads, onnx)

    @classmethod
    def from_model(
        cls,
        net: FPN,
        gripper: str,
        device: str | torch.device | None = None,
        batch_size: int = 8,
        decode: str | float = AUTO,
        magnitude: str = AUTO,
        frame_gate: str | float = AUTO,
        tta: str = AUTO,
        backend: str = TORCH,
        threads: int | None = None,
    ) -> VpecNetEstimator:
        """Wrap an in-memory model (benchmarks, training previews); torch unless asked."""
        est = cls.__new__(cls)
        est._setup(net.eval(), gripper, device, batch_size, Path("<memory>"), {}, decode,
                   magnitude, frame_gate, tta, AUTO, backend, threads)
        return est

    def _setup(
        self,
        net: FPN | None,
        gripper: str,
        device: str | torch.device | None,
        batch_size: int,
        path: Path,
        checkpoint: dict[str, Any],
        decode: str | float,
        magnitude: str = AUTO,
        frame_gate: str | float = AUTO,
        tta: str = AUTO,
        force_calibration: str | os.PathLike[str] = AUTO,
        backend: str = AUTO_BACKEND,
        threads: int | None = None,
        onnx: bytes | None = None,
    ) -> None:
        self.decode = resolve(decode, checkpoint)
        self.magnitude = resolve_magnitude(magnitude, checkpoint)
        self.frame_gate = resolve_gate(frame_gate, checkpoint)
        self.flip_average = resolve_tta(tta, checkpoint)
        self.device = pick_device(device)
        self.checkpoint, self.path = checkpoint, path
        self.gripper = check_gripper(gripper)
        self.batch_size = max(1, int(batch_size))
        self.backend = choose_backend(backend, self.device)
        if net is None and self.backend == TORCH:
            raise InvalidInputError(
                f"{path.name} is an ONNX model: run it with backend='onnxruntime' or "
                "'openvino' (or 'auto' with one installed)")
        self.net: FPN | None = None
        if net is not None:
            fuse_batchnorm(net.eval())
            self.net = net.to(self.device)
            self.net.flip_average = self.flip_average
            self.variant, self.input_size = self.net.variant, self.net.input_size
        else:
            w, h = checkpoint["input_size"]
            self.variant, self.input_size = str(checkpoint["variant"]), (int(w), int(h))
        self.precision = precision(checkpoint)
        timed = backend == AUTO_BACKEND and timed_choice()
        self.network = self._network(net, onnx, threads, timed=timed)
        self._values = class_values(self.gripper).astype(np.float32)
        self._area_cache: dict[tuple[bytes, int, int], FloatArray] = {}
        self.force_calibration = resolve_calibration(force_calibration, checkpoint, path)

    def _network(
        self, net: FPN | None, onnx: bytes | None, threads: int | None, timed: bool
    ) -> Network:
        """The forward pass on :attr:`backend`; a checkpoint is exported to ONNX if need be.
        ``timed`` (``auto``, unless :data:`~vpec_vpecnet.runtime.UNTIMED_ENV` is set): with both
        ONNX runtimes installed, keep the faster on this model."""
        if self.backend == TORCH:
            assert self.net is not None
            return TorchNetwork(self.net, self.device)
        if onnx is None:
            assert net is not None
            onnx = cached_export(net, self.path) if self.path.is_file() else export_bytes(net)
        n = int(threads) if threads is not None else torch.get_num_threads()
        have = [b for b in ONNX_BACKENDS if b in installed_backends()] if timed else []
        if len(have) < 2:
            return onnx_network(self.backend, onnx, n, self.flip_average)
        nets = {b: onnx_network(b, onnx, n, self.flip_average) for b in have}
        w, h = self.input_size
        self.backend = fastest(nets, np.zeros((1, 3, h, w), np.float32))
        return nets[self.backend]

    def save_force_calibration(
        self, calibration: ForceCalibration, out: str | os.PathLike[str]
    ) -> Path:
        """Write a copy of this model's checkpoint that carries ``calibration`` (a ``.pt``
        path), or the calibration alone as JSON (any other suffix)."""
        dest = Path(out)
        if dest.suffix != ".pt":
            return super().save_force_calibration(calibration, dest)
        if not self.path.is_file() or self.path.suffix.lower() == ".onnx":
            raise InvalidInputError(
                f"this estimator's model ({self.path}) is not a checkpoint file; write the "
                "calibration as JSON instead (an --out path ending in .json)")
        ck = read_checkpoint(self.path)
        ck.pop("path", None)
        ck["force_calibration"] = calibration.to_dict()
        dest.parent.mkdir(parents=True, exist_ok=True)
        tmp = dest.with_suffix(".pt.tmp")
        torch.save(ck, tmp)
        os.replace(tmp, dest)
        return dest

    @property
    def decoding(self) -> str:
        """The decoding rule in use, in words."""
        return describe(self.decode, self.magnitude, self.frame_gate, self.flip_average)

    def _pixel_area(self, frame: Frame) -> FloatArray:
        assert frame.homography is not None
        w, h = frame.size
        key = (frame.homography.tobytes(), w, h)
        area = self._area_cache.get(key)
        if area is None:
            if len(self._area_cache) > 16:
                self._area_cache.clear()
            area = pixel_area_map(frame.homography, w, h)
            self._area_cache[key] = area
        return area

    def _prepare(self, frame: Frame) -> tuple[npt.NDArray[np.float32], Crop]:
        crop = frame_crop(frame, self.input_size)
        return normalise(crop_image(frame.image, crop)), crop

    def _decode(self, logits: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        return decode_batch(logits, self._values, self.decode, self.magnitude, self.frame_gate)

    def _pressure_crops(self, batch: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        return self._decode(self.network(np.ascontiguousarray(batch, dtype=np.float32)))

    def predict_crops(self, batch: npt.NDArray[np.float32]) -> FloatArray:
        """Normalised crops (N, 3, H, W) -> crop-space pressure (N, H, W) in Pa."""
        return np.asarray(self._pressure_crops(batch), dtype=np.float64)

    def stages(self, frame: Frame) -> dict[str, Callable[[], object]]:
        """One call per stage of :meth:`estimate` on ``frame``, each on the previous stage's
        output, so ``vpec bench estimator`` can time where a frame's time goes."""
        crop = frame_crop(frame, self.input_size)
        rgb = crop_image(frame.image, crop)
        x = normalise(rgb)[None]
        logits = self.network(x)
        pressure = self._decode(logits)[0]
        return {
            "crop": lambda: crop_image(frame.image, frame_crop(frame, self.input_size)),
            "normalise": lambda: normalise(rgb),
            "network": lambda: self.network(x),
            "decode": lambda: self._decode(logits),
            "warp_back": lambda: self._finish(pressure, crop, frame),
        }

    def _finish(
        self, pressure_crop: npt.NDArray[np.floating[Any]], crop: Crop, frame: Frame
    ) -> PressureImage:
        assert frame.homography is not None
        pimg = PressureImage(
            pressure=np.clip(uncrop(pressure_crop, crop), 0.0, None),
            homography=frame.homography,
            pixel_area=self._pixel_area(frame),
            timestamp=frame.timestamp,
            camera=frame.camera,
        )
        cal = self.force_calibration
        return pimg if cal is None else cal.apply_image(pimg)

    def estimate(self, frame: Frame) -> PressureImage:
        """Estimate per-pixel pressure (Pa) for one frame, aligned with its pixels."""
        x, crop = self._prepare(frame)
        return self._finish(self._pressure_crops(x[None])[0], crop, frame)

    def estimate_batch(self, frames: Sequence[Frame]) -> list[PressureImage]:
        """Estimate several frames, ``batch_size`` per forward pass."""
        out: list[PressureImage] = []
        for i in range(0, len(frames), self.batch_size):
            chunk = frames[i : i + self.batch_size]
            prepared = [self._prepare(f) for f in chunk]
            preds = self._pressure_crops(np.stack([p[0] for p in prepared]))
            out += [
                self._finish(p, c, f)
                for p, (_, c), f in zip(preds, prepared, chunk, strict=True)
            ]
        return out
