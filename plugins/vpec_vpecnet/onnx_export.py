"""VPEC-Net as one ONNX file: the network, plus what decoding and force readout need.

The graph is the plain network (batch norm folded into the convolutions, batch size free, no
test-time flip: the runtime does that, as :class:`~vpec_vpecnet.model.FPN` does in torch).
The checkpoint's other entries (variant, gripper, layout, tuned decoding, force calibration)
travel as JSON in the file's metadata under :data:`METADATA_KEY`, so an ``.onnx`` loads as its
checkpoint does. When the estimator runs a ``.pt`` on ONNX Runtime or OpenVINO it exports it
here and keeps the file in a cache keyed by the checkpoint's bytes, so the export (seconds)
happens once per model and machine.
"""

from __future__ import annotations

import copy
import hashlib
import importlib
import json
import os
import tempfile
import warnings
from pathlib import Path
from typing import Any

import torch

from vpec_skills.errors import BackendUnavailableError, CheckpointError
from vpec_vpecnet.model import FPN, fuse_batchnorm

METADATA_KEY = "vpecnet"
"""The ONNX metadata entry holding the checkpoint's entries as JSON."""
INPUT, OUTPUT = "input", "logits"
OPSET = 17
EXPORT_VERSION = 1
"""Bumped whenever the exported graph changes, so cached exports are redone."""
CACHE_ENV = "VPEC_CACHE_DIR"
"""Overrides where exports of ``.pt`` checkpoints are cached (default ``~/.cache/vpec-skills``)."""
_SKIP = frozenset({"state_dict", "path", "optimizer", "optimiser", "scheduler", "rng", "scaler"})


def import_optional(module: str, extra: str) -> Any:
    """Import an optional runtime, or raise BackendUnavailableError naming the extra."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise BackendUnavailableError(
            f"{module} is not installed: pip install 'vpec-skills[{extra}]' (or {module})"
        ) from exc


def export_bytes(net: FPN) -> bytes:
    """``net`` (any device, any mode) as ONNX bytes: eval mode, batch norm fused, no flip."""
    plain = fuse_batchnorm(copy.deepcopy(net).cpu().eval())
    assert isinstance(plain, FPN)
    plain.flip_average = False
    w, h = plain.input_size
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")
        file = Path(tmp) / "model.onnx"
        torch.onnx.export(
            plain, (torch.zeros(1, 3, h, w),), file, dynamo=False, input_names=[INPUT],
            output_names=[OUTPUT], opset_version=OPSET, do_constant_folding=True,
            dynamic_axes={INPUT: {0: "batch"}, OUTPUT: {0: "batch"}},
        )
        return file.read_bytes()


def checkpoint_metadata(checkpoint: dict[str, Any], net: FPN) -> dict[str, Any]:
    """The checkpoint's JSON-able entries (no weights, no training state), and the layout."""
    meta: dict[str, Any] = {}
    for key, value in checkpoint.items():
        if key in _SKIP:
            continue
        try:
            json.dumps(value)
        except (TypeError, ValueError):
            continue
        meta[key] = value
    meta.update(format="vpecnet", variant=net.variant, input_size=list(net.input_size),
                classes=net.classes, export_version=EXPORT_VERSION)
    return meta


def with_metadata(model: bytes, meta: dict[str, Any]) -> bytes:
    """ONNX bytes with ``meta`` stored under :data:`METADATA_KEY`."""
    onnx = import_optional("onnx", "onnx")
    proto = onnx.load_from_string(model)
    kept = [p for p in proto.metadata_props if p.key != METADATA_KEY]
    del proto.metadata_props[:]
    proto.metadata_props.extend(kept)
    entry = proto.metadata_props.add()
    entry.key, entry.value = METADATA_KEY, json.dumps(meta)
    out: bytes = proto.SerializeToString()
    return out


def read_onnx(path: str | os.PathLike[str]) -> tuple[bytes, dict[str, Any]]:
    """An exported model's bytes and its checkpoint entries; CheckpointError if it is not one."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise CheckpointError(f"cannot read ONNX model {p}: {exc}") from exc
    return data, metadata_of(data, str(p))


def metadata_of(data: bytes, name: str = "the model") -> dict[str, Any]:
    """The checkpoint entries an exported model's bytes carry; CheckpointError if none."""
    onnx = import_optional("onnx", "onnx")
    try:
        proto = onnx.load_from_string(data)
    except Exception as exc:  # protobuf raises DecodeError and others on garbage
        raise CheckpointError(f"{name} is not an ONNX model: {type(exc).__name__}: {exc}") from exc
    props = {e.key: e.value for e in proto.metadata_props}
    if METADATA_KEY not in props:
        raise CheckpointError(
            f"{name} carries no VPEC-Net metadata; export it with `vpec export onnx`")
    meta = json.loads(props[METADATA_KEY])
    if not isinstance(meta, dict) or meta.get("format") != "vpecnet":
        raise CheckpointError(f"{name}: its VPEC-Net metadata is not a vpecnet checkpoint's")
    return meta


def model_bytes(net: FPN, checkpoint: dict[str, Any]) -> bytes:
    """``net`` exported, carrying ``checkpoint``'s entries as metadata."""
    return with_metadata(export_bytes(net), checkpoint_metadata(checkpoint, net))


def write_model(data: bytes, out: str | os.PathLike[str]) -> Path:
    """Write exported model bytes to ``out`` (an ``.onnx`` path), atomically."""
    dest = Path(out)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_suffix(dest.suffix + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, dest)
    return dest


def export_model(
    net: FPN, checkpoint: dict[str, Any], out: str | os.PathLike[str]
) -> Path:
    """Write ``net`` and ``checkpoint``'s entries to ``out`` (an ``.onnx`` path), atomically."""
    return write_model(model_bytes(net, checkpoint), out)


def cache_dir() -> Path:
    """Where exports of checkpoints are cached."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "vpec-skills"


def cached_export(net: FPN, source: Path) -> bytes:
    """``net`` as ONNX bytes, loaded from or written to the cache keyed by ``source``'s bytes;
    an unreadable checkpoint or unwritable cache only costs the export."""
    try:
        digest = hashlib.sha256(source.read_bytes()).hexdigest()[:32]
    except OSError:
        return export_bytes(net)
    file = cache_dir() / "onnx" / f"{digest}-v{EXPORT_VERSION}-torch{torch.__version__}.onnx"
    if file.is_file():
        return file.read_bytes()
    data = export_bytes(net)
    try:
        file.parent.mkdir(parents=True, exist_ok=True)
        tmp = file.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_bytes(data)
        os.replace(tmp, file)
    except OSError:
        pass
    return data
