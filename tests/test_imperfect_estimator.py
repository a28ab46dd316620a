"""The ``imperfect`` estimator: exact pressure made wrong as the learned model's is."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from vpec_fake import FakeCamera, FakeDriver, FakeEstimator, FakeWorld, ImperfectEstimator

from vpec_skills.errors import InvalidInputError
from vpec_skills.registry import load_estimator

EXACT: dict[str, Any] = dict(scale_error=0.0, offset_error=0.0, drop_probability=0.0,
                             delay_frames=0, slide_gain=1.0)
"""Options that switch every distortion off."""


def _rig(**options: Any) -> tuple[FakeWorld, FakeCamera, ImperfectEstimator]:
    """A fake world pressing 2 N (0.005 m into the 400 N/m table), its camera and the
    estimator with ``options``."""
    w = FakeWorld(lift=0.295, object_xy=None)
    d = FakeDriver(w)
    return w, FakeCamera(w), ImperfectEstimator(driver=d, **options)


def test_registered_and_exact_with_every_distortion_off() -> None:
    d = FakeDriver(lift=0.295, object_xy=None)
    est = load_estimator("imperfect", driver=d, **EXACT)
    assert isinstance(est, ImperfectEstimator) and isinstance(est.base, FakeEstimator)
    cam = FakeCamera(driver=d)
    for _ in range(5):
        frame = cam.read()
        got = est.estimate(frame)
        assert np.allclose(got.pressure, d.world.pressure(frame.timestamp).pressure)
        assert got.timestamp == frame.timestamp and got.force == pytest.approx(2.0)


def test_the_pose_error_stays_with_the_pose() -> None:
    w, cam, est = _rig(drop_probability=0.0, delay_frames=0)
    first = [est.estimate(cam.read()).force for _ in range(3)]
    assert first[0] == pytest.approx(first[2]) and first[0] != pytest.approx(2.0, abs=0.01)
    assert est.pose_error((50.0, 60.0), 160) == est.pose_error((50.0, 60.0), 160)
    assert est.pose_error((50.0, 60.0), 160) != est.pose_error((140.0, 20.0), 160)
    again = ImperfectEstimator(driver=FakeDriver(w), drop_probability=0.0, delay_frames=0)
    assert again.estimate(cam.read()).force == pytest.approx(first[0])
    other = ImperfectEstimator(driver=FakeDriver(w), seed=1, drop_probability=0.0,
                               delay_frames=0)
    assert other.estimate(cam.read()).force != pytest.approx(first[0])


def test_the_pose_error_has_the_spread_asked_for() -> None:
    gains, offsets = [], []
    for seed in range(300):
        est = ImperfectEstimator(driver=FakeDriver(), seed=seed, scale_error=0.2,
                                 offset_error=0.8)
        g, o = est.pose_error((80.0, 60.0), 160)
        gains.append(g)
        offsets.append(o)
    assert np.std(gains) == pytest.approx(0.2, rel=0.2)
    assert np.std(offsets) == pytest.approx(0.8, rel=0.2)
    assert abs(np.mean(offsets)) < 0.15 and abs(np.mean(gains) - 1.0) < 0.04


def test_the_offset_ramps_in_over_light_touches() -> None:
    w, cam, est = _rig(scale_error=0.0, offset_error=1.0, offset_ramp=1.0, drop_probability=0.0,
                       delay_frames=0)
    full = est.estimate(cam.read()).force - 2.0
    w.lift = w.targets["lift"] = w.tip_length - 0.00125
    light = est.estimate(cam.read()).force - 0.5
    assert abs(full) > 0.05
    assert light == pytest.approx(full * 0.5)


def test_sliding_and_closing_under_read() -> None:
    w, cam, est = _rig(scale_error=0.0, offset_error=0.0, drop_probability=0.0, delay_frames=0,
                       slide_gain=0.25, slide_hold=0.2)
    for _ in range(3):
        assert est.estimate(cam.read()).force == pytest.approx(2.0)
    w.targets["base"] += 0.05
    est.estimate(cam.read())
    assert est.estimate(cam.read()).force == pytest.approx(0.5)
    assert est.last is not None and est.last.sliding
    w.targets["base"] = w.odom = w.base
    reads = [est.estimate(cam.read()).force for _ in range(12)]
    assert reads[-1] == pytest.approx(2.0)
    assert sum(f < 1.0 for f in reads) == pytest.approx(0.2 * w.rate, abs=1)
    w.targets["gripper"] = 0.0
    est.estimate(cam.read())
    assert est.estimate(cam.read()).force == pytest.approx(0.5)


def test_a_dropped_touch_reads_nothing_for_its_time() -> None:
    w = FakeWorld(lift=0.301, object_xy=None)
    cam = FakeCamera(w)
    est = ImperfectEstimator(FakeDriver(w), scale_error=0.0, offset_error=0.0,
                             drop_probability=1.0, drop_time=0.3, delay_frames=0)
    w.targets["lift"] = 0.29
    reads = []
    for _ in range(30):
        frame = cam.read()
        reads.append((w.force(), est.estimate(frame).force))
    touching = [(f, e) for f, e in reads if f > 0.05]
    blind = [f for f, e in touching if e == 0.0]
    assert len(blind) == pytest.approx(0.3 * w.rate, abs=1)
    assert all(e == pytest.approx(f) for f, e in touching[len(blind):])


def test_the_estimate_comes_frames_late() -> None:
    w, cam, late = _rig(**{**EXACT, "delay_frames": 2})
    w.targets["lift"] = 0.28
    truth, got = [], []
    for _ in range(8):
        frame = cam.read()
        truth.append(w.force())
        est = late.estimate(frame)
        got.append(est.force)
        assert est.timestamp == frame.timestamp
    assert got[:2] == [0.0, 0.0]
    assert got[2:] == pytest.approx(truth[:-2])


def test_blind_below_reads_light_touches_as_nothing() -> None:
    w, cam, est = _rig(**{**EXACT, "blind_below": 2.5})
    assert est.estimate(cam.read()).force == 0.0
    w.lift = w.targets["lift"] = 0.29
    assert est.estimate(cam.read()).force == pytest.approx(4.0)


def test_each_estimate_states_its_spread() -> None:
    _w, cam, est = _rig(scale_error=0.2, offset_error=0.6, drop_probability=0.0, delay_frames=0)
    got = est.estimate(cam.read())
    assert got.force_std == pytest.approx(math.hypot(0.2 * got.force, 0.6))
    _w, cam, fixed = _rig(force_std=0.9)
    assert fixed.estimate(cam.read()).force_std == 0.9


@pytest.mark.parametrize(("options", "match"), [
    ({"scale_error": 1.0}, "scale_error"), ({"offset_error": -0.1}, "offset_error"),
    ({"slide_gain": 1.5}, "slide_gain"), ({"drop_probability": 2.0}, "drop_probability"),
    ({"drop_time": math.nan}, "drop_time"), ({"delay_frames": 1.5}, "delay_frames"),
    ({"delay_frames": -1}, "delay_frames"), ({"error_length": 0.0}, "error_length"),
    ({"force_std": 0.0}, "force_std"), ({"seed": "a"}, "seed"), ({"base": 3}, "base"),
    ({"base": "imperfect"}, "exact base"), ({"offset_ramp": -1.0}, "offset_ramp"),
])
def test_bad_options_are_clear_errors(options: dict[str, Any], match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        ImperfectEstimator(driver=FakeDriver(), **options)


def test_a_base_that_does_not_fit_the_rig_says_which_to_name() -> None:
    with pytest.raises(InvalidInputError, match="name the rig's exact estimator with base="):
        ImperfectEstimator(driver=object())


def test_wraps_the_sims_oracle() -> None:
    pytest.importorskip("mujoco")
    from vpec_skills.registry import load_camera, load_driver

    with load_driver("sim", scene="tendon_table", seed=0) as drv, \
            load_camera("sim", driver=drv, view=0) as cam:
        est = load_estimator("imperfect", driver=drv, camera=cam, base="oracle", **EXACT)
        oracle = load_estimator("oracle", driver=drv, camera=cam)
        drv.move_by("lift", -0.2)
        forces = []
        for _ in range(40):
            frame = cam.read()
            got, exact = est.estimate(frame), oracle.estimate(frame)
            assert np.allclose(got.pressure, exact.pressure)
            forces.append(got.force)
        assert est.gripper == oracle.gripper and max(forces) > 0.5
