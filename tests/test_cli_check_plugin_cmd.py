"""``vpec check-plugin``: one line per rule, the exit code, --json."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import stevedore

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


def test_a_plugin_its_options_do_not_build_is_one_error(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["check-plugin", "detectors", "color"]) == 1
    captured = capsys.readouterr()
    assert "ColorDetector needs a preset or HSV ranges" in captured.err
    assert "FAIL" not in captured.out
    assert main(["check-plugin", "detectors", "color", "--option", "preset=penny"]) == 0


def test_bad_namespace_and_name(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check-plugin", "datasets", "sim"]) == 1
    assert "no contract for namespace 'datasets'" in capsys.readouterr().err
    assert main(["check-plugin", "cameras", "nope"]) == 1
    assert "no camera plugin named 'nope'" in capsys.readouterr().err


def test_a_broken_plugin_fails_its_rule_with_exit_1(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A driver registered as a third party's would be (its distribution's entry points) and
    whose move blocks (tests/broken_plugins.py)."""
    dist = tmp_path / "broken_plugins-0.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-plugins\nVersion: 0.0\n")
    (dist / "entry_points.txt").write_text(
        "[vpec_skills.drivers]\nblocking = broken_plugins:BlockingDriver\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    # stevedore reads each namespace once per process; this plugin is installed into this one.
    monkeypatch.setattr(stevedore.ExtensionManager, "ENTRY_POINT_CACHE", {})
    assert main(["check-plugin", "drivers", "blocking"]) == 1
    out = capsys.readouterr().out.splitlines()
    fails = [line for line in out if line.startswith("FAIL")]
    assert fails == ["FAIL  move_to() returns at once: right after it the joint has covered less "
                     "than half of a long move, which runs while the caller reads frames."]
    assert out[-1] == "12 passed, 1 failed, 0 skipped"
