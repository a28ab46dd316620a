"""The contract runner behind ``vpec check-plugin``: each contract fails a plugin that breaks one
of its rules on that rule alone, and names it."""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np
import pytest
from broken_plugins import (
    BackwardSensor,
    BGRCamera,
    BlockingDriver,
    DeafMakeContact,
    KilopascalEstimator,
    StopBeforeConnectRaises,
    WorstFirstDetector,
)
from vpec_fake import FakeWorld, make_context
from vpec_fake.camera import FakeCamera

from vpec_skills.errors import InvalidInputError, PluginError
from vpec_skills.testing.contracts import (
    CameraContract,
    ColourReference,
    Contract,
    DetectorContract,
    DriverContract,
    EstimatorContract,
    SensorContract,
    SkillContract,
)
from vpec_skills.testing.runner import (
    Companion,
    Rig,
    RuleResult,
    namespace_of,
    plugin_fixtures,
    run_contract,
)
from vpec_skills.types import Frame


def _value(v: Any) -> Callable[[], Any]:
    return lambda: contextlib.nullcontext(v)


def _fresh(make: Callable[[], Any]) -> Callable[[], Any]:
    return lambda: contextlib.nullcontext(make())


def _failed(results: list[RuleResult]) -> dict[str, str]:
    return {r.check: r.detail for r in results if r.outcome == "FAIL"}


def _run(contract: type[Contract], **fixtures: Callable[[], Any]) -> dict[str, str]:
    return _failed(run_contract(contract, fixtures))


def test_a_blocking_move_fails_only_the_non_blocking_rule() -> None:
    failed = _run(DriverContract, make_driver=_value(BlockingDriver))
    assert set(failed) == {"test_move_does_not_block"}
    assert "waited for the motion" in failed["test_move_does_not_block"]


def test_a_stop_that_raises_before_connect_fails_that_rule() -> None:
    failed = _run(DriverContract, make_driver=_value(StopBeforeConnectRaises))
    assert set(failed) == {"test_stop_before_connect"}
    assert "RuntimeError: not connected" in failed["test_stop_before_connect"]


class _RedDisc(CameraContract):
    colour_reference = ColourReference(pixel=(90, 60), rgb=(200, 40, 40))


def test_bgr_frames_fail_only_the_rgb_rule() -> None:
    failed = _run(_RedDisc, camera=_fresh(lambda: BGRCamera(FakeWorld())))
    assert set(failed) == {"test_colours_are_rgb"}
    assert "(40, 40, 200)" in failed["test_colours_are_rgb"]
    assert _run(_RedDisc, camera=_fresh(lambda: FakeCamera(FakeWorld()))) == {}


class _Pressed(EstimatorContract):
    @pytest.fixture
    def reference_press(self, frames: list[Frame]) -> tuple[Frame, float]:
        return frames[-1], WORLD.force()


WORLD = FakeWorld(lift=0.29)


def test_kilopascal_fails_only_the_unit_rule() -> None:
    frames = _fresh(lambda: [FakeCamera(WORLD).read() for _ in range(2)])
    failed = _run(_Pressed, estimator=_fresh(lambda: KilopascalEstimator(WORLD)), frames=frames)
    assert set(failed) == {"test_pressure_in_pascal"}
    assert "not Pa" in failed["test_pressure_in_pascal"]


def _two_pennies() -> Frame:
    img = np.full((200, 300, 3), 235, np.uint8)
    cv2.circle(img, (80, 100), 9, (184, 115, 51), -1)
    cv2.circle(img, (220, 60), 7, (184, 115, 51), -1)
    return Frame(img, 0.0, homography=np.diag([1000.0, 1000.0, 1.0]))


def test_a_detector_worst_first_fails_only_the_order_rule() -> None:
    empty = Frame(np.full((200, 300, 3), 235, np.uint8), 0.0,
                  homography=np.diag([1000.0, 1000.0, 1.0]))
    failed = _run(DetectorContract, detector=_fresh(lambda: WorstFirstDetector(preset="penny")),
                  object_frame=_value(_two_pennies()), empty_frame=_value(empty))
    assert set(failed) == {"test_best_first"}
    assert "not best first" in failed["test_best_first"]


def test_timestamps_going_back_fail_only_that_sensor_rule() -> None:
    failed = _run(SensorContract, sensor=_fresh(BackwardSensor))
    assert set(failed) == {"test_timestamps_never_go_back"}


def test_a_skill_deaf_to_cancel_fails_only_the_cancel_rule() -> None:
    failed = _run(SkillContract, make_skill=_value(lambda **kw: DeafMakeContact(target_force=2.0,
                                                                                 **kw)),
                  skill_context=_fresh(lambda: make_context()[2]))
    assert set(failed) == {"test_cancel_stops"}
    assert "left no result" in failed["test_cancel_stops"]


def test_the_rule_and_the_skip_reason_are_reported() -> None:
    results = run_contract(CameraContract, {"camera": _fresh(lambda: FakeCamera(FakeWorld()))})
    by = {r.check: r for r in results}
    assert by["test_timestamps_go_forward"].outcome == "PASS"
    assert by["test_timestamps_go_forward"].rule.startswith("Timestamps only go forward")
    assert by["test_colours_are_rgb"].outcome == "SKIP"
    assert "colour_reference" in by["test_colours_are_rgb"].detail


def test_a_real_robot_moves_only_when_allowed() -> None:
    fx = {"make_driver": _value(BlockingDriver)}
    held = {r.check: r for r in run_contract(DriverContract, fx, real_robot=True)}
    assert held["test_move_does_not_block"].outcome == "SKIP"
    assert "--allow-motion" in held["test_move_does_not_block"].detail
    assert held["test_stop_is_idempotent"].outcome == "PASS"
    moved = run_contract(DriverContract, fx, real_robot=True, allow_motion=True)
    assert set(_failed(moved)) == {"test_move_does_not_block"}


def test_a_missing_fixture_is_a_failure_naming_it() -> None:
    results = run_contract(SensorContract, {})
    assert {r.outcome for r in results} == {"FAIL"}
    assert all("sensor" in r.detail for r in results)


def test_namespaces() -> None:
    assert namespace_of("drivers") == namespace_of("driver") == "vpec_skills.drivers"
    assert namespace_of("vpec_skills.skills") == "vpec_skills.skills"
    with pytest.raises(InvalidInputError, match="namespaces: drivers"):
        namespace_of("datasets")


def test_plugin_fixtures_give_the_estimator_frames_of_its_companion_camera() -> None:
    rig = Rig(Companion("fake"), Companion("fake"))
    try:
        fx = plugin_fixtures("estimators", "fake", {}, rig)
        assert set(fx) == {"estimator", "frames"}
        assert _failed(run_contract(EstimatorContract, fx)) == {}
    finally:
        rig.close()
    with pytest.raises(PluginError, match="no driver plugin named 'nope'"):
        plugin_fixtures("drivers", "nope", {}, Rig())


def test_a_registered_skill_runs_on_the_fake_rig(monkeypatch: pytest.MonkeyPatch) -> None:
    from vpec_skills.registry import load_plugin_class
    from vpec_skills.skills import MakeContact
    from vpec_skills.testing.runner import SKILLS_NAMESPACE

    monkeypatch.setattr("vpec_skills.testing.runner.load_plugin_class", lambda ns, name: MakeContact
                        if ns == SKILLS_NAMESPACE else load_plugin_class(ns, name))
    fx = plugin_fixtures("skills", "make-contact", {"target_force": 2.0}, Rig())
    results = run_contract(SkillContract, fx)
    assert len(results) == 8 and _failed(results) == {}
