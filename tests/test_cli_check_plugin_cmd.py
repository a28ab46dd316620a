"""``vpec check-plugin``: one line per rule, the exit code, --json."""

from __future__ import annotations

import json

import pytest

from vpec_skills.cli.main import main


def test_a_built_in_driver_passes_line_by_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check-plugin", "drivers", "fake"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "vpec_skills.drivers fake: DriverContract"
    assert "PASS  stop() never raises before connect(): a new, unconnected driver takes it " \
           "quietly (a skill's clean-up may stop a robot that never came up)." in out
    assert out[-1] == "13 passed, 0 failed, 0 skipped"


def test_json_and_the_companion_rig(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check-plugin", "estimators", "fake", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["contract"] == "EstimatorContract" and doc["passed"] is True
    outcomes = {r["check"]: r["outcome"] for r in doc["rules"]}
    assert outcomes["test_batch_equals_repeated_estimate"] == "PASS"
    assert outcomes["test_pressure_in_pascal"] == "SKIP"


def test_a_failing_rule_gives_exit_1_and_says_why(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check-plugin", "detectors", "color"]) == 1
    out = capsys.readouterr().out
    assert "FAIL  A frame of the empty table gives an empty list" in out
    assert "ColorDetector needs a preset or HSV ranges" in out
    assert main(["check-plugin", "detectors", "color", "--option", "preset=penny"]) == 0


def test_bad_namespace_and_name(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check-plugin", "datasets", "sim"]) == 1
    assert "no contract for namespace 'datasets'" in capsys.readouterr().err
    assert main(["check-plugin", "cameras", "nope"]) == 1
    assert "no camera plugin named 'nope'" in capsys.readouterr().err
