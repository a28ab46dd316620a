"""The ``vpec`` entry point and ``vpec plugins``."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from vpec_skills.cli.main import main


def test_plugins_json_lists_every_namespace(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plugins", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for ns in ("cameras", "estimators", "drivers", "detectors"):
        assert f"vpec_skills.{ns}" in doc
    names = {p["name"] for p in doc["vpec_skills.drivers"]}
    assert {"sim", "stretch"} <= names
    assert all(p["distribution"] == "vpec-skills" for p in doc["vpec_skills.drivers"])


def test_plugins_lists_the_skills_with_their_distribution(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["plugins", "--json", "--namespace", "vpec_skills.skills"]) == 0
    doc = json.loads(capsys.readouterr().out)["vpec_skills.skills"]
    built_in = {p["name"]: p for p in doc if p["distribution"] == "vpec-skills"}
    assert set(built_in) == {"make-contact", "trace-path", "grasp"}
    assert built_in["grasp"]["target"] == "vpec_skills.skills.grasp:GraspSmallObject"
    assert all(p["error"] is None for p in doc)


def test_plugins_text(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plugins", "--namespace", "vpec_skills.commands"]) == 0
    out = capsys.readouterr().out
    assert "plugins" in out and "List registered plugins" in out


def test_no_command_and_bad_arguments_exit_non_zero(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 2
    with pytest.raises(SystemExit) as exc:
        main(["plugins", "--namespace", "nope"])
    assert exc.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_console_script_help() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "vpec_skills.cli.main", "--help"],
        capture_output=True, text=True, check=True,
    )
    assert "plugins" in out.stdout
