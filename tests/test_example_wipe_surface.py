"""The example skill package docs/examples/wipe_surface, installed as its author would.

The package is copied out of the tree, installed with pip (no dependencies, no build
isolation, no index: nothing downloads) into a folder of its own that is put on the path of
the processes that run it, and run as ``vpec run`` runs any skill, in a fresh process. The
project's environment is not touched: other tests, run at the same time by other workers, list
every installed skill and must not see one half installed.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

EXAMPLE = Path(__file__).parents[1] / "docs" / "examples" / "wipe_surface"
VPEC = [sys.executable, "-m", "vpec_skills.cli.main"]


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """The environment of a process that has the example installed."""
    root = tmp_path_factory.mktemp("example")
    src, site = root / "wipe_surface", root / "site"
    shutil.copytree(EXAMPLE, src)
    subprocess.run([sys.executable, "-m", "pip", "-q", "install", "--no-deps",
                    "--no-build-isolation", "--no-index", "--target", str(site), str(src)],
                   check=True, capture_output=True, text=True, timeout=300)
    path = os.pathsep.join(p for p in (str(site), os.environ.get("PYTHONPATH")) if p)
    return {**os.environ, "PYTHONPATH": path, "OMP_NUM_THREADS": "1"}


def _run(env: dict[str, str], *args: str, out: Path) -> dict[str, Any]:
    proc = subprocess.run([*VPEC, "run", "wipe-surface", *args, "--no-video", "--json",
                           "--out", str(out)], capture_output=True, text=True, env=env,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc: dict[str, Any] = json.loads(proc.stdout)
    return doc


def test_the_installed_skill_is_listed(installed: dict[str, str]) -> None:
    proc = subprocess.run([*VPEC, "plugins", "--json", "--namespace", "vpec_skills.skills"],
                          capture_output=True, text=True, check=True, env=installed)
    doc = json.loads(proc.stdout)["vpec_skills.skills"]
    wipe = [p for p in doc if p["name"] == "wipe-surface"]
    assert wipe and wipe[0]["distribution"] == "vpec-wipe-surface" and not wipe[0]["error"]


def test_it_wipes_on_the_fake_rig(installed: dict[str, str], tmp_path: Path) -> None:
    doc = _run(installed, "--driver", "fake", "--camera", "fake", "--estimator", "fake",
               "--param", "strokes=2", out=tmp_path / "run")
    assert doc["status"] == "SUCCEEDED", doc["message"]
    assert doc["message"] == "2 strokes of 0.03 m at 2.0 N"
    phases = [row["phase"] for row in json.loads((tmp_path / "run" / "telemetry.json")
                                                 .read_text())]
    assert list(dict.fromkeys(phases)) == ["touch", "stroke"]


@pytest.mark.slow
def test_it_wipes_on_the_sim(installed: dict[str, str], tmp_path: Path) -> None:
    doc = _run(installed, "--driver", "sim", "--estimator", "oracle", out=tmp_path / "run")
    assert doc["status"] == "SUCCEEDED", doc["message"]
    assert doc["skill"] == "wipe_surface" and doc["children"][0]["skill"] == "make_contact"
