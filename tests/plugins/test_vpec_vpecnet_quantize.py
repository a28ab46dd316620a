"""int8 quantisation of exported VPEC-Net models (:mod:`vpec_vpecnet.quantize`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

from vpec_vpecnet.estimator import VpecNetEstimator
from vpec_vpecnet.onnx_export import metadata_of, model_bytes
from vpec_vpecnet.quantize import INT8, precision, quantize_int8

from vpec_skills.bench import bench_frame
from vpec_skills.errors import CheckpointError, InvalidInputError


def _float_export(est: VpecNetEstimator) -> bytes:
    assert est.net is not None
    ck = {k: v for k, v in est.checkpoint.items() if k != "force_calibration"}
    ck["gripper"] = est.gripper
    return model_bytes(est.net, ck)


@pytest.fixture(scope="module")
def tendon() -> VpecNetEstimator:
    return VpecNetEstimator("tendon", backend="torch")


@pytest.mark.parametrize("gripper", ["tendon", "pneumatic"])
def test_int8_model_reads_a_pressing_frame_as_the_float_one_does(
    gripper: str, tmp_path: Path
) -> None:
    frame, _ = bench_frame(gripper, 480, 384)
    ref = VpecNetEstimator(gripper, backend="torch")
    crop, _ = ref._prepare(frame)
    crop = crop.reshape(1, *crop.shape[-3:])
    out = tmp_path / "int8.onnx"
    out.write_bytes(quantize_int8(_float_export(ref), np.concatenate([crop, crop[..., ::-1]])))
    est = VpecNetEstimator(str(out))
    assert est.precision == INT8 and ref.precision == "float32"
    assert est.decoding == ref.decoding and est.gripper == gripper
    a, b = ref.estimate(frame), est.estimate(frame)
    ma, mb = a.pressure > 1000.0, b.pressure > 1000.0
    assert ma.sum() > 100
    assert (ma & mb).sum() / (ma | mb).sum() >= 0.7
    assert b.force == pytest.approx(a.force, rel=0.3)


def test_int8_keeps_the_metadata_and_says_so(tendon: VpecNetEstimator) -> None:
    w, h = tendon.input_size
    crops = np.random.default_rng(0).standard_normal((2, 3, h, w)).astype(np.float32)
    meta = metadata_of(quantize_int8(_float_export(tendon), crops, reduce_range=False))
    assert precision(meta) == INT8 and meta["calibration_frames"] == 2
    assert meta["reduce_range"] is False and meta["gripper"] == "tendon"
    assert meta["input_size"] == [w, h]


def test_refuses_bad_calibration_crops_and_double_quantisation(
    tendon: VpecNetEstimator,
) -> None:
    model = _float_export(tendon)
    w, h = tendon.input_size
    with pytest.raises(InvalidInputError, match="N >= 1"):
        quantize_int8(model, np.zeros((0, 3, h, w), np.float32))
    with pytest.raises(InvalidInputError, match=f"\\(N, 3, {h}, {w}\\)"):
        quantize_int8(model, np.zeros((1, 3, h + 8, w), np.float32))
    bad = np.zeros((1, 3, h, w), np.float32)
    bad[0, 0, 0, 0] = np.nan
    with pytest.raises(InvalidInputError, match="NaN"):
        quantize_int8(model, bad)
    int8 = quantize_int8(model, np.zeros((1, 3, h, w), np.float32))
    with pytest.raises(InvalidInputError, match="already int8"):
        quantize_int8(int8, np.zeros((1, 3, h, w), np.float32))
    with pytest.raises(CheckpointError, match="not an ONNX model"):
        quantize_int8(b"not a model", np.zeros((1, 3, h, w), np.float32))
