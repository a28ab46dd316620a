"""The example skill package docs/examples/wipe_surface, installed as its author would.

The package is copied out of the tree, installed into this environment with pip (no
dependencies, no build isolation, no index: nothing downloads) and run as ``vpec run`` runs
any skill, in a fresh process (a plugin installed while a process runs is seen by the next).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

EXAMPLE = Path(__file__).parents[1] / "docs" / "examples" / "wipe_surface"
VPEC = [sys.executable, "-m", "vpec_skills.cli.main"]


def _pip(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "pip", "-q", *args], check=True,
                   capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    src = tmp_path_factory.mktemp("example") / "wipe_surface"
    shutil.copytree(EXAMPLE, src)
    _pip("install", "--no-deps", "--no-build-isolation", "--no-index", str(src))
    yield
    _pip("uninstall", "-y", "vpec-wipe-surface")


def _run(*args: str, out: Path) -> dict[str, Any]:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([*VPEC, "run", "wipe-surface", *args, "--no-video", "--json",
                           "--out", str(out)], capture_output=True, text=True, env=env,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc: dict[str, Any] = json.loads(proc.stdout)
    return doc


def test_the_installed_skill_is_listed(installed: None) -> None:
    proc = subprocess.run([*VPEC, "plugins", "--json", "--namespace", "vpec_skills.skills"],
                          capture_output=True, text=True, check=True)
    doc = json.loads(proc.stdout)["vpec_skills.skills"]
    wipe = [p for p in doc if p["name"] == "wipe-surface"]
    assert wipe and wipe[0]["distribution"] == "vpec-wipe-surface" and not wipe[0]["error"]


def test_it_wipes_on_the_fake_rig(installed: None, tmp_path: Path) -> None:
    doc = _run("--driver", "fake", "--camera", "fake", "--estimator", "fake",
               "--param", "strokes=2", out=tmp_path / "run")
    assert doc["status"] == "SUCCEEDED", doc["message"]
    assert doc["message"] == "2 strokes of 0.03 m at 2.0 N"
    phases = [row["phase"] for row in json.loads((tmp_path / "run" / "telemetry.json")
                                                 .read_text())]
    assert list(dict.fromkeys(phases)) == ["touch", "stroke"]


@pytest.mark.slow
def test_it_wipes_on_the_sim(installed: None, tmp_path: Path) -> None:
    doc = _run("--driver", "sim", "--estimator", "oracle", out=tmp_path / "run")
    assert doc["status"] == "SUCCEEDED", doc["message"]
    assert doc["skill"] == "wipe_surface" and doc["children"][0]["skill"] == "make_contact"
