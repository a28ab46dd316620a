"""Saving and loading VPEC-Net checkpoints, ours and VPEC's released state dicts alike.

Ours is a dict ``{"format": "vpecnet", "variant", "gripper", "config", "state_dict", ...}``
(training checkpoints add the optimiser, step and RNG state). A bare state dict, as VPEC
saves (``stretch_nopinch_59.pt``), is taken as the ``full`` variant.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

from vpec_skills.errors import CheckpointError, CheckpointNotFoundError
from vpec_skills.types import GRIPPERS
from vpec_vpecnet.model import FPN, LIGHT_CONFIG, VARIANTS, build_model

FORMAT = "vpecnet"
MODELS_DIR = Path(__file__).resolve().parent / "models"


def bundled_path(gripper: str, variant: str = "light") -> Path:
    """Where the bundled model for ``gripper`` / ``variant`` lies."""
    return MODELS_DIR / f"{gripper}_{variant}.pt"


def model_path(spec: str, variant: str = "light") -> Path:
    """A checkpoint named by gripper (the bundled model) or by path."""
    return bundled_path(spec, variant) if spec in GRIPPERS else Path(spec).expanduser()


def bundled_models() -> list[Path]:
    """The bundled checkpoints present in the package."""
    return sorted(MODELS_DIR.glob("*.pt")) if MODELS_DIR.is_dir() else []


def _strip_prefix(sd: dict[str, Any]) -> dict[str, Any]:
    for prefix in ("module.", "model."):
        if sd and all(k.startswith(prefix) for k in sd):
            sd = {k[len(prefix) :]: v for k, v in sd.items()}
    return sd


def read_checkpoint(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Load a checkpoint file into our dict form; raise CheckpointError naming the problem."""
    p = Path(path)
    if not p.is_file():
        raise CheckpointNotFoundError(f"checkpoint {p} does not exist")
    try:
        obj = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch.load raises many types on garbage (IndexError included)
        raise CheckpointError(
            f"checkpoint {p} is corrupt or not a torch file: {type(exc).__name__}: {exc}"
        ) from exc
    if not isinstance(obj, dict):
        raise CheckpointError(f"checkpoint {p} holds a {type(obj).__name__}, not a state dict")
    if obj.get("format") == FORMAT:
        ck = dict(obj)
    elif all(isinstance(v, torch.Tensor) for v in obj.values()):
        ck = {"format": FORMAT, "variant": "full", "gripper": None, "config": {},
              "state_dict": obj}
    elif "state_dict" in obj and isinstance(obj["state_dict"], dict):
        ck = {"format": FORMAT, "variant": obj.get("variant", "full"),
              "gripper": obj.get("gripper"), "config": obj.get("config", {}),
              "state_dict": obj["state_dict"]}
    else:
        raise CheckpointError(f"checkpoint {p} is neither a VPEC-Net checkpoint nor a state dict")
    if ck.get("variant") not in VARIANTS:
        raise CheckpointError(f"checkpoint {p} names unknown variant {ck.get('variant')!r}")
    ck["state_dict"] = _strip_prefix(dict(ck["state_dict"]))
    ck["path"] = str(p)
    return ck


def model_from_checkpoint(ck: dict[str, Any]) -> FPN:
    """Build the model a checkpoint describes and load its weights strictly (as float32)."""
    cfg = {k: v for k, v in dict(ck.get("config") or {}).items() if k in LIGHT_CONFIG}
    if ck["variant"] == "light":
        cfg.setdefault("fine_channels", 0)
    model = build_model(ck["variant"], **(cfg if ck["variant"] == "light" else {}))
    sd = {k: v.float() if v.is_floating_point() else v for k, v in ck["state_dict"].items()}
    try:
        model.load_state_dict(sd, strict=True)
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()
        detail = "; ".join(line.strip() for line in first[:3])
        raise CheckpointError(
            f"checkpoint {ck.get('path', '?')} does not match the {ck['variant']} VPEC-Net "
            f"model: {detail[:400]}"
        ) from exc
    return model


def load_model(path: str | os.PathLike[str]) -> tuple[FPN, dict[str, Any]]:
    """Read a checkpoint and build its model; returns (model in eval mode, checkpoint dict)."""
    ck = read_checkpoint(path)
    model = model_from_checkpoint(ck)
    model.eval()
    return model, ck


def model_config(model: FPN) -> dict[str, Any]:
    """What :func:`model_from_checkpoint` needs to rebuild ``model``."""
    if model.variant == "full":
        return {}
    enc: Any = model.encoder
    dec: Any = model.decoder
    head: Any = model.segmentation_head
    return {
        "widths": list(getattr(enc, "out_channels", (3, *LIGHT_CONFIG["widths"]))[1:]),
        "pyramid_channels": int(dec.p5.out_channels),
        "segmentation_channels": int(head[0].in_channels),
        "dropout": float(dec.dropout.p),
        "gn_groups": int(dec.seg_blocks[3].block[0].block[1].num_groups),
        "input_size": list(model.input_size),
        "fine_channels": model.fine.hidden if model.fine is not None else 0,
    }


def save_model(
    path: str | os.PathLike[str],
    model: FPN,
    gripper: str,
    half: bool = False,
    **extra: Any,
) -> Path:
    """Save a deployable checkpoint (fp16 weights when ``half``), atomically."""
    sd = {
        k: (v.detach().cpu().half() if half and v.is_floating_point() else v.detach().cpu())
        for k, v in model.state_dict().items()
    }
    doc = {"format": FORMAT, "variant": model.variant, "gripper": gripper,
           "config": model_config(model), "state_dict": sd, **extra}
    return atomic_save(doc, path)


def atomic_save(doc: Any, path: str | os.PathLike[str]) -> Path:
    """torch.save to a temporary file, then rename over ``path``."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(p.suffix + ".tmp")
    torch.save(doc, tmp)
    os.replace(tmp, p)
    return p
