"""Every built-in plugin passes its contract (vpec_skills.testing.contracts).

Covered: the fake and sim drivers; the stretch and stretch4 drivers only where no robot is
needed (before connect); the fake, sim and opencv cameras (the realsense one needs a device);
the fake, oracle and vpecnet estimators (the remote one needs a server); the colour and fake
detectors; the sim and replay sensors (the sensel one needs a device); the three built-in
skills on the fake rig. The sim pieces share one world per class, built once.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest

from vpec_skills.interfaces import Camera, PressureEstimator, RobotDriver
from vpec_skills.registry import load_camera, load_detector, load_driver, load_estimator
from vpec_skills.testing.contracts import (
    CameraContract,
    ColourReference,
    DetectorContract,
    DriverContract,
    EstimatorContract,
    SkillContract,
)
from vpec_skills.types import Frame


class TestFakeDriver(DriverContract):
    @pytest.fixture
    def make_driver(self) -> Callable[[], RobotDriver]:
        return lambda: load_driver("fake")
