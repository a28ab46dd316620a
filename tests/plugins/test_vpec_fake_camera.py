"""The fake camera is the rig's clock and needs the fake world."""

from __future__ import annotations

import pytest
from vpec_fake.camera import FakeCamera
from vpec_fake.world import HOMOGRAPHY, FakeWorld

from vpec_skills.errors import InvalidInputError, PluginLoadError
from vpec_skills.registry import load_camera, load_driver


def test_each_read_advances_one_frame() -> None:
    w = FakeWorld(rate=30.0)
    cam = FakeCamera(w)
    f1, f2 = cam.read(), cam.read()
    assert f2.timestamp - f1.timestamp == pytest.approx(1 / 30)
    assert w.step_count == 2 and f1.size == (160, 120)
    assert f1.homography is not None
    assert (f1.homography == HOMOGRAPHY).all()


def test_loaded_with_the_fake_driver_shows_its_world() -> None:
    drv = load_driver("fake")
    cam = load_camera("fake", driver=drv)
    cam.read()
    assert drv.world.step_count == 1  # type: ignore[attr-defined]


def test_without_a_world_is_a_clear_error() -> None:
    with pytest.raises(InvalidInputError, match="fake driver"):
        FakeCamera()
    with pytest.raises((InvalidInputError, PluginLoadError)):
        load_camera("fake")
