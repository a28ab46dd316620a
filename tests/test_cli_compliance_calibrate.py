"""``vpec calibrate compliance`` on the sim: presses and closes, the fit, the file and errors."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from vpec_skills.cli.main import main
from vpec_skills.compliance import Compliance

pytest.importorskip("mujoco")


def _calibrate(tmp_path: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> dict[str, Any]:
    out = tmp_path / "unit.json"
    rc = main(["calibrate", "compliance", "--driver", "sim", "--out", str(out), "--presses", "2",
               "--closes", "1", "--json", *extra])
    assert rc == 0
    report: dict[str, Any] = json.loads(capsys.readouterr().out)
    assert Compliance.load(out).grip_coupling == report["grip_coupling"]
    return report


def test_the_tendon_unit_gets_its_grip_coupling(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from vpec_sim.driver import bundled_compliance

    bundled = Compliance.load(bundled_compliance("tendon"))
    report = _calibrate(tmp_path, capsys, "--driver-opt", "gripper_unit=0")
    assert report["no_grip_coupling"] is None
    assert report["grip_coupling"] == pytest.approx(bundled.grip_coupling, rel=0.1)
    assert "1 closes at a standing lift" in report["source"]


def test_a_gripper_that_does_not_close_on_the_sensor_keeps_no_coupling(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    report = _calibrate(tmp_path, capsys, "--driver-opt", "gripper=pneumatic")
    assert report["grip_coupling"] == 0.0
    assert report["no_grip_coupling"]
    assert report["stiffness"] > 0


def test_a_negative_number_of_closes_is_a_clear_error(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["calibrate", "compliance", "--out", str(tmp_path / "u.json"), "--closes", "-1"])
    assert rc != 0
    assert "--closes must be 0 or more" in capsys.readouterr().err
