"""The fake world's physics: compliance, speed limits, effort trip, pinch, drawn pressure."""

from __future__ import annotations

import pytest
from vpec_fake.world import AREA, PA_PER_LEVEL, FakeWorld, blob_image, to_px


def test_force_is_linear_in_the_press() -> None:
    w = FakeWorld(lift=0.295, stiffness=400.0)
    assert w.force() == pytest.approx(2.0)
    assert FakeWorld(lift=0.31).force() == 0.0


def test_lift_moves_at_its_speed_limit() -> None:
    w = FakeWorld(rate=30.0, lift_speed=0.03)
    w.targets["lift"] = 0.0
    w.step()
    assert w.lift == pytest.approx(0.33 - 0.001)


def test_pressing_past_the_effort_limit_trips_a_fault_and_holds() -> None:
    w = FakeWorld(lift=0.30, lift_max_force=20.0)
    w.limits["lift"] = 0.1
    w.targets["lift"] = 0.2
    for _ in range(30):
        w.step()
    assert "lift:effort_limit" in w.faults
    assert w.targets["lift"] == w.lift
    assert w.force() / 20.0 > 0.1


def test_closing_on_the_object_pinches_and_lifts_it() -> None:
    w = FakeWorld(base=0.080, arm=0.050, lift=0.298)
    w.targets["gripper"] = 0.0
    for _ in range(30):
        w.step()
    assert w.held and w.aperture == pytest.approx(w.object_width)
    w.targets["lift"] = 0.35
    for _ in range(60):
        w.step()
    assert w.object_z > 0.005
    assert (w.image()[..., 0] == 200).sum() == 0


def test_blob_image_carries_the_force() -> None:
    p = blob_image([to_px((0.05, 0.05)), to_px((0.07, 0.05))], [1.0, 1.5])
    assert p.force == pytest.approx(2.5, rel=1e-6)


def test_show_pressure_draws_it_in_green() -> None:
    w = FakeWorld(lift=0.295, show_pressure=True)
    img = w.image()
    drawn = float((img[..., 1] * PA_PER_LEVEL * AREA).sum())
    assert drawn == pytest.approx(2.0, rel=0.1)
    assert (FakeWorld(lift=0.295, object_xy=None).image()[..., 1] == 90).all()
