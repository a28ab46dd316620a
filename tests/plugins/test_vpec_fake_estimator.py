"""The fake estimator: exact pressure with a world, decoded pressure without one."""

from __future__ import annotations

import pytest
from vpec_fake.camera import FakeCamera
from vpec_fake.estimator import FakeEstimator, decode_pressure
from vpec_fake.world import FakeWorld

from vpec_skills.errors import InvalidInputError
from vpec_skills.registry import load_driver, load_estimator
from vpec_skills.types import Frame


def test_exact_pressure_of_the_world() -> None:
    w = FakeWorld(lift=0.296)
    frame = FakeCamera(w).read()
    assert FakeEstimator(w).estimate(frame).force == pytest.approx(w.force(), rel=1e-6)


def test_dropped_calls_raise() -> None:
    w = FakeWorld()
    est = FakeEstimator(w, drop={2})
    frame = FakeCamera(w).read()
    est.estimate(frame)
    with pytest.raises(RuntimeError):
        est.estimate(frame)
    est.estimate(frame)


def test_loaded_with_the_driver() -> None:
    drv = load_driver("fake", lift=0.29)
    est = load_estimator("fake", driver=drv)
    assert est.world is drv.world  # type: ignore[attr-defined]


def test_without_a_world_it_reads_the_drawn_pressure() -> None:
    w = FakeWorld(lift=0.295, show_pressure=True)
    frame = FakeCamera(w).read()
    p = FakeEstimator().estimate(frame)
    assert p.force == pytest.approx(w.force(), rel=0.1)
    assert p.pressure.shape == (120, 160)


def test_decoding_needs_a_homography() -> None:
    frame = FakeCamera(FakeWorld()).read()
    with pytest.raises(InvalidInputError):
        decode_pressure(Frame(frame.image, 0.0, "x"))


def test_a_frame_without_homography_is_refused_with_a_world_too() -> None:
    w = FakeWorld()
    frame = FakeCamera(w).read()
    with pytest.raises(InvalidInputError, match="homography"):
        FakeEstimator(w).estimate(Frame(frame.image, frame.timestamp, "x"))
