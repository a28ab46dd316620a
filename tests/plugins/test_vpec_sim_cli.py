"""``vpec sim snapshot``, ``vpec sim presets`` and ``vpec data``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vpec_skills.cli.main import main


def test_snapshot_writes_pngs_and_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "snap"
    rc = main(
        [
            "sim",
            "snapshot",
            "--scene",
            "tendon_sensor",
            "--out",
            str(out),
            "--view",
            "0",
            "--width",
            "160",
            "--height",
            "128",
            "--force",
            "2",
            "--json",
        ]
    )
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["force_n"] >= 2.0 and doc["gripper"] == "tendon"
    for name in ("pressure.png", "cam0_image.png", "cam0_overlay.png", "snapshot.json"):
        assert (out / name).stat().st_size > 100
    assert len(doc["views"][0]["homography"]) == 3


def test_presets_and_bad_scene(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", "presets", "--json"]) == 0
    assert "grasp_penny" in json.loads(capsys.readouterr().out)["presets"]
    rc = main(["sim", "snapshot", "--scene", "nope", "--out", str(tmp_path)])
    assert rc == 1
    assert "no scene preset" in capsys.readouterr().err


def test_data_synth_then_info(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "camp"
    assert main(["data", "synth", "--gripper", "tendon", "--out", str(out), "--sequences", "1",
                 "--frames", "2", "--cameras", "1", "--width", "96", "--height", "80",
                 "--test-fraction", "1", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert (res["recorded"], res["test"]) == (1, 1)
    assert main(["data", "info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["parts"]["tendon/test"] == {"sequences": 1, "frames": 2, "images": 2}
