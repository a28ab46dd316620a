"""Shared pytest set-up: headless rendering, and the ``hardware`` marker's skip."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip tests marked ``hardware`` unless VPEC_HARDWARE=1 says a real robot is attached."""
    if os.environ.get("VPEC_HARDWARE") == "1":
        return
    skip = pytest.mark.skip(reason="needs real hardware; set VPEC_HARDWARE=1 on the robot")
    for item in items:
        if "hardware" in item.keywords:
            item.add_marker(skip)
