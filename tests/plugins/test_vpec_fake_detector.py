"""The fake detector sees the object only while it lies on the table."""

from __future__ import annotations

import numpy as np
import pytest
from vpec_fake.camera import FakeCamera
from vpec_fake.detector import FakeDetector
from vpec_fake.world import FakeWorld

from vpec_skills.registry import load_detector, load_driver
from vpec_skills.types import Frame


def test_finds_the_object_at_its_pixel() -> None:
    w = FakeWorld(object_xy=(0.08, 0.05))
    (det,) = FakeDetector(w).detect(FakeCamera(w).read())
    assert det.centroid == pytest.approx((90.0, 60.0))


def test_nothing_when_absent_or_lifted() -> None:
    w = FakeWorld(object_xy=None)
    assert FakeDetector(w).detect(FakeCamera(w).read()) == []
    w2 = FakeWorld()
    frame = FakeCamera(w2).read()
    w2.object_z = 0.01
    assert FakeDetector(w2).detect(frame) == []


def test_loaded_with_the_driver() -> None:
    drv = load_driver("fake")
    assert load_detector("fake", driver=drv).world is drv.world  # type: ignore[attr-defined]


def test_nothing_in_a_frame_that_does_not_show_it() -> None:
    w = FakeWorld()
    frame = FakeCamera(w).read()
    grey = Frame(np.full_like(frame.image, 90), frame.timestamp, "fake")
    assert FakeDetector(w).detect(grey) == []
