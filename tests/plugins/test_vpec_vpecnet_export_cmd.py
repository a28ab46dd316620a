"""``vpec export onnx`` on a bundled model and on a calibrated checkpoint."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from vpec_vpecnet.estimator import VpecNetEstimator

from vpec_skills.cli.main import main
from vpec_skills.force_calibration import ForceCalibration

pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")


def test_exports_the_bundled_model(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "tendon.onnx"
    assert main(["export", "onnx", "--model", "tendon", "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["gripper"] == "tendon" and doc["input_size"] == [240, 192]
    assert doc["max_abs_logit_difference"] < 1e-2
    est = VpecNetEstimator(str(out))
    assert est.decoding == VpecNetEstimator("tendon", backend="torch").decoding == doc["decoding"]


def test_keeps_a_force_calibration(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cal = ForceCalibration((0.0, 2.0, 6.0), (0.0, 1.0, 4.0), (1.0, 4.0), (0.3, 0.6))
    side = VpecNetEstimator("tendon", backend="torch").save_force_calibration(
        cal, tmp_path / "cal.json")
    out = tmp_path / "m.onnx"
    assert main(["export", "onnx", "--model", "tendon", "--force-calibration", str(side),
                 "--out", str(out)]) == 0
    assert "force calibration kept" in capsys.readouterr().out
    assert VpecNetEstimator(str(out)).force_calibration == cal


def test_refuses_another_suffix(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["export", "onnx", "--out", str(tmp_path / "m.pt")]) == 1
    assert ".onnx" in capsys.readouterr().err
