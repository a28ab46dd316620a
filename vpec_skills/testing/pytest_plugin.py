"""The pytest side of the conformance contracts: the ``--allow-motion`` flag and the marker.

Installed with vpec-skills as a ``pytest11`` plugin, so a test module that subclasses a
contract (:mod:`vpec_skills.testing.contracts`) gets them without a conftest.
"""

from __future__ import annotations

import pytest

MOTION_MARKER = "vpec_motion"
ALLOW_MOTION = "--allow-motion"


def pytest_addoption(parser: pytest.Parser) -> None:
    """Declare ``--allow-motion``: run the contract checks that move a real robot."""
    parser.addoption(
        ALLOW_MOTION, action="store_true", default=False,
        help="run the vpec contract checks that move a real robot (clear its workspace first)",
    )


def pytest_configure(config: pytest.Config) -> None:
    """Declare the marker the moving checks carry."""
    config.addinivalue_line(
        "markers", f"{MOTION_MARKER}: a contract check that moves the robot; on a real robot "
        f"it runs only with {ALLOW_MOTION}",
    )
