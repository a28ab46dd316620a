"""ONNX export: the checkpoint's entries travel in the file, an ``.onnx`` loads as its checkpoint,
and exports of checkpoints are cached."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from vpec_vpecnet.checkpoint import read_checkpoint, save_model
from vpec_vpecnet.estimator import VpecNetEstimator
from vpec_vpecnet.model import build_light
from vpec_vpecnet.onnx_export import (
    METADATA_KEY,
    cache_dir,
    cached_export,
    export_bytes,
    export_model,
    read_onnx,
)

from vpec_skills.errors import CheckpointError, InvalidInputError
from vpec_skills.force_calibration import ForceCalibration

onnx = pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

DECODE = {"contact_probability": 0.7, "magnitude": "geometric", "frame_probability": 0.95,
          "tta": "flip"}


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    torch.manual_seed(0)
    root = tmp_path_factory.mktemp("ox")
    plain = save_model(root / "m.pt", build_light(), "pneumatic", decode=DECODE)
    cal = ForceCalibration((0.0, 2.0, 6.0), (0.0, 1.0, 4.0), (1.0, 4.0), (0.3, 0.6))
    return VpecNetEstimator(str(plain), backend="torch").save_force_calibration(
        cal, root / "cal.pt")


def test_the_file_carries_decoding_size_and_calibration(calibrated: Path, tmp_path: Path) -> None:
    ck = read_checkpoint(calibrated)
    src = VpecNetEstimator(str(calibrated), backend="torch")
    assert src.net is not None
    out = export_model(src.net, ck, tmp_path / "m.onnx")
    _, meta = read_onnx(out)
    assert meta["gripper"] == "pneumatic" and meta["variant"] == "light"
    assert meta["input_size"] == list(src.input_size)
    assert meta["decode"] == DECODE
    assert meta["force_calibration"] == ck["force_calibration"]
    assert "state_dict" not in meta and "path" not in meta

    est = VpecNetEstimator(str(out))
    assert est.backend in ("onnxruntime", "openvino") and est.net is None
    assert est.gripper == "pneumatic" and est.input_size == src.input_size
    assert est.decoding == src.decoding
    assert est.force_calibration == src.force_calibration
    w, h = src.input_size
    x = np.random.default_rng(0).standard_normal((1, 3, h, w)).astype(np.float32)
    assert float(np.abs(est.network(x) - src.network(x)).max()) <= 1e-4


def test_an_onnx_model_needs_an_onnx_backend(calibrated: Path, tmp_path: Path) -> None:
    src = VpecNetEstimator(str(calibrated), backend="torch")
    assert src.net is not None
    out = export_model(src.net, read_checkpoint(calibrated), tmp_path / "m.onnx")
    with pytest.raises(InvalidInputError, match="ONNX model"):
        VpecNetEstimator(str(out), backend="torch")
    cal = ForceCalibration((0.0, 2.0), (0.0, 1.0), (1.0,), (0.3,))
    with pytest.raises(InvalidInputError, match="JSON"):
        VpecNetEstimator(str(out)).save_force_calibration(cal, tmp_path / "x.pt")


def test_refuses_files_that_are_not_exports(tmp_path: Path) -> None:
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"\x00not a model")
    with pytest.raises(CheckpointError, match="not an ONNX model"):
        read_onnx(junk)
    bare = tmp_path / "bare.onnx"
    bare.write_bytes(export_bytes(build_light()))
    with pytest.raises(CheckpointError, match="vpec export onnx"):
        VpecNetEstimator(str(bare))
    with pytest.raises(CheckpointError, match="cannot read"):
        read_onnx(tmp_path / "missing.onnx")


def test_checkpoint_exports_are_cached_by_content(calibrated: Path) -> None:
    net = VpecNetEstimator(str(calibrated), backend="torch").net
    assert net is not None
    first = cached_export(net, calibrated)
    files = list((cache_dir() / "onnx").glob("*.onnx"))
    assert files and any(f.read_bytes() == first for f in files)
    assert cached_export(net, calibrated) == first
    proto = onnx.load_from_string(first)
    assert METADATA_KEY not in {p.key for p in proto.metadata_props}, "the graph alone"
