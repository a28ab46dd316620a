"""``vpec export onnx``: a VPEC-Net model as one ``.onnx`` file for ONNX Runtime or OpenVINO."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from vpec_skills.cli.base import Command, add_json_flag, emit_json
from vpec_skills.types import GRIPPERS

FORMATS = ("onnx",)


class ExportCommand(Command):
    """Export a model (bundled, checkpoint or VPEC's released state dict) to ONNX, with its
    decoding, crop size and force calibration in the file's metadata."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("format", choices=FORMATS)
        parser.add_argument("--model", default="tendon", help="gripper name (the bundled "
                            "model) or checkpoint path")
        parser.add_argument("--variant", choices=("light", "full"), default="light",
                            help="with a gripper name: which bundled model")
        parser.add_argument("--gripper", choices=GRIPPERS,
                            help="the gripper, where the checkpoint does not say")
        parser.add_argument("--force-calibration", default="auto", help="the force calibration "
                            "to carry: auto (the checkpoint's), none, or a calibration JSON")
        parser.add_argument("--out", required=True, help="the .onnx file to write")
        add_json_flag(parser)

    def run(self, args: argparse.Namespace) -> int:
        import numpy as np

        from vpec_skills.errors import InvalidInputError
        from vpec_vpecnet.estimator import VpecNetEstimator
        from vpec_vpecnet.onnx_export import export_model
        from vpec_vpecnet.runtime import ONNXRUNTIME, TORCH, installed_backends

        out = Path(args.out)
        if out.suffix.lower() != ".onnx":
            raise InvalidInputError(f"--out must end in .onnx, got {out}")
        ref = VpecNetEstimator(args.model, variant=args.variant, gripper=args.gripper,
                               device="cpu", backend=TORCH, tta="none",
                               force_calibration=args.force_calibration)
        assert ref.net is not None
        ck = {k: v for k, v in ref.checkpoint.items() if k != "force_calibration"}
        ck["gripper"] = ref.gripper
        if ref.force_calibration is not None:
            ck["force_calibration"] = ref.force_calibration.to_dict()
        export_model(ref.net, ck, out)
        doc: dict[str, Any] = {
            "out": str(out), "model": str(ref.path), "gripper": ref.gripper,
            "variant": ref.variant, "input_size": list(ref.input_size),
            "decoding": ref.decoding, "bytes": out.stat().st_size,
            "force_calibration": ref.force_calibration is not None,
        }
        if ONNXRUNTIME in installed_backends():
            onnx = VpecNetEstimator(str(out), device="cpu", backend=ONNXRUNTIME, tta="none")
            w, h = ref.input_size
            x = np.random.default_rng(0).standard_normal((1, 3, h, w)).astype(np.float32)
            doc["max_abs_logit_difference"] = float(np.abs(onnx.network(x) - ref.network(x)).max())
        if args.json:
            emit_json(doc)
        else:
            check = doc.get("max_abs_logit_difference")
            print(f"wrote {out} ({doc['bytes'] / 1e6:.1f} MB): {doc['variant']} {doc['gripper']} "
                  f"model, {doc['input_size'][0]}x{doc['input_size'][1]}, {doc['decoding']}, "
                  f"force calibration {'kept' if doc['force_calibration'] else 'none'}"
                  + ("" if check is None else f"; ONNX Runtime vs torch logits {check:.1e}"))
        return 0
