"""Shared pytest set-up: headless rendering, an untimed backend choice, and the ``hardware``
marker's skip."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("VPEC_UNTIMED_BACKEND", "1")
"""``backend="auto"`` would time ONNX Runtime against OpenVINO where both are installed and keep
the faster, which on a loaded machine changes from run to run; the suite takes the fixed order
(the timing itself is tested with a fake clock). Subprocesses inherit it."""


@pytest.fixture(autouse=True, scope="session")
def _export_cache(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Keep the estimator's ONNX exports of test checkpoints out of the user's cache."""
    os.environ.setdefault("VPEC_CACHE_DIR", str(tmp_path_factory.mktemp("export_cache")))


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip tests marked ``hardware`` unless VPEC_HARDWARE=1 says a real robot is attached."""
    if os.environ.get("VPEC_HARDWARE") == "1":
        return
    skip = pytest.mark.skip(reason="needs real hardware; set VPEC_HARDWARE=1 on the robot")
    for item in items:
        if "hardware" in item.keywords:
            item.add_marker(skip)
