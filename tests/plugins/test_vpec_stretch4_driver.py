"""The stretch4 driver against a double of hello-robot-stretch4-body (fake_stretch4_body/).

The double has the real package's module, class and method names and signatures (checked
against the real package where it is importable), logs every call and holds motion commands
until ``push_command()``, as the RobotClient does.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from vpec_stretch4.driver import Stretch4Driver

from vpec_skills.errors import (
    DriverError,
    DriverUnavailableError,
    InvalidInputError,
    NotHomedError,
    RunStopError,
    UnsupportedCommandError,
)
from vpec_skills.registry import load_driver

FAKE_DIR = Path(__file__).parent / "fake_stretch4_body"
REAL = importlib.util.find_spec("stretch4_body") is not None


def _purge() -> None:
    for name in [m for m in sys.modules if m == "stretch4_body" or m.startswith("stretch4_body.")]:
        del sys.modules[name]


@pytest.fixture
def hw(monkeypatch: pytest.MonkeyPatch) -> Iterator[Any]:
    """A fresh fake stretch4_body on sys.path; yields its server knobs and call log."""
    _purge()
    monkeypatch.syspath_prepend(str(FAKE_DIR))
    fake = importlib.import_module("stretch4_body._fake")
    yield fake.reset()
    _purge()


def _connected(**kw: Any) -> Stretch4Driver:
    d = Stretch4Driver(**kw)
    d.connect()
    return d


def _pushed(hw: Any) -> list[str]:
    return [name for batch in hw.pushed for name, _a, _k in batch]


def test_registered() -> None:
    assert isinstance(load_driver("stretch4"), Stretch4Driver)


def test_missing_package_is_one_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    _purge()
    monkeypatch.setitem(sys.modules, "stretch4_body", None)
    with pytest.raises(DriverUnavailableError, match=r"vpec-skills\[stretch4\]"):
        Stretch4Driver().connect()


def test_server_not_running(hw: Any) -> None:
    hw.running = False
    with pytest.raises(DriverUnavailableError, match="stretch_body_server --launch"):
        Stretch4Driver(ip_address="10.0.0.7").connect()
    assert hw.names()[-1] == "stop"


def test_startup_false_with_a_server(hw: Any) -> None:
    hw.startup_ok = False
    with pytest.raises(DriverError, match="returned False") as exc:
        Stretch4Driver().connect()
    assert not isinstance(exc.value, DriverUnavailableError)
    assert hw.names()[-1] == "stop"


def test_client_that_cannot_be_built(hw: Any) -> None:
    hw.init_error = KeyError("robot_params")
    with pytest.raises(DriverUnavailableError, match="RobotClient"):
        Stretch4Driver().connect()


def test_not_homed_stops_and_disconnects(hw: Any) -> None:
    hw.homed = False
    d = Stretch4Driver()
    with pytest.raises(NotHomedError, match="stretch_robot_home"):
        d.connect()
    assert "omnibase.hard_stop" in hw.names() and hw.names()[-1] == "stop"
    with pytest.raises(DriverError, match="not connected"):
        d.state()


def test_home_true_homes(hw: Any) -> None:
    hw.homed = False
    _connected(home=True)
    assert "home" in hw.names()


def test_runstopped_at_connect(hw: Any) -> None:
    hw.runstop = True
    with pytest.raises(RunStopError, match="run-stop"):
        Stretch4Driver().connect()
    assert "omnibase.hard_stop" in hw.names() and hw.names()[-1] == "stop"


def test_bad_contact_mode_lists_the_servers(hw: Any) -> None:
    with pytest.raises(InvalidInputError, match="high_sensitivity_manipulation"):
        Stretch4Driver(contact_mode="gentle").connect()
    assert hw.names()[-1] == "stop"


def test_contact_mode_is_set_and_restored(hw: Any) -> None:
    d = _connected(contact_mode="high_sensitivity_manipulation")
    assert hw.find("set_guarded_contact_sensitivity") == [(("high_sensitivity_manipulation",), {})]
    d.close()
    assert hw.find("set_guarded_contact_sensitivity")[-1] == (("default",), {})
    assert hw.names()[-1] == "stop"


def test_lift_arm_wrist_commands_are_pushed_in_si(hw: Any) -> None:
    d = _connected(speeds={"lift": 0.05})
    d.move_to("lift", 0.6)
    d.move_by("arm", 0.02)
    d.move_to("wrist_yaw", 0.5)
    assert hw.find("lift.move_to")[0] == ((0.6,), {"v_m": 0.05, "a_m": None,
                                                  "req_calibration": True})
    assert hw.find("arm.move_by")[0][0] == (0.02,)
    assert hw.find("end_of_arm.move_to")[0][0] == ("wrist_yaw", 0.5, None, None)
    assert {"lift.move_to", "arm.move_by", "end_of_arm.move_to"} <= set(_pushed(hw))


def test_targets_are_clipped_to_the_robots_limits(hw: Any) -> None:
    d = _connected()
    d.move_to("lift", 5.0)
    assert hw.find("lift.move_to")[0][0] == (1.2,)
    assert d.joint_limits()["wrist_yaw"] == pytest.approx((-1.134, 4.276), abs=1e-3)


def test_base_is_omnidirectional(hw: Any) -> None:
    d = _connected()
    hw.x = 0.10
    d.move_to("base", 0.25)
    d.move_base(0.0, -0.03)
    d.rotate_by(0.2)
    d.set_base_velocity(0.01, 0.02, 0.0)
    tb = hw.find("omnibase.translate_by")
    assert tb[0][0] == pytest.approx((0.15, 0.0)) and tb[1][0] == (0.0, -0.03)
    assert hw.find("omnibase.rotate_by")[0][0] == (0.2,)
    assert hw.find("omnibase.set_velocity")[0][0] == (0.01, 0.02, 0.0)


def test_gripper_aperture_goes_through_the_tool_metadata(hw: Any) -> None:
    d = _connected()
    d.move_to("gripper", 0.075)
    (args, _kw), = hw.find("end_of_arm.move_to")
    assert args[0] == "stretch_gripper" and args[1] == pytest.approx(50.0)
    hw.gripper_command = 20.0
    assert d.state().positions["gripper"] == pytest.approx(0.03)
    d.move_by("gripper", 0.015)
    assert hw.find("end_of_arm.move_to")[-1][0][1] == pytest.approx(30.0)
    assert d.joint_limits()["gripper"] == (0.0, 0.150)


def test_no_gripper_tool(hw: Any) -> None:
    hw.tool = "tablet"
    d = _connected()
    with pytest.raises(UnsupportedCommandError):
        d.move_to("gripper", 0.02)
    assert "gripper" not in d.state().positions


def test_state_efforts_faults_and_motion(hw: Any) -> None:
    d = _connected()
    hw.lift_effort_pct = 2.0
    hw.moving = True
    s = d.state()
    assert s.efforts["lift"] == pytest.approx(-0.10)
    assert s.positions["lift"] == 0.5 and s.positions["base"] == 0.0
    assert s.moving and s.timestamp == 100.0
    hw.guarded = "lift"
    assert "lift:guarded_contact" in d.state().faults


def test_effort_limit_trips_once_and_stops(hw: Any) -> None:
    d = _connected(effort_limits={"lift": 0.05})
    hw.lift_effort_pct = 2.0
    n = hw.names().count("omnibase.hard_stop")
    assert "lift:effort_limit" in d.state().faults
    assert hw.names().count("omnibase.hard_stop") == n + 1
    d.state()
    assert hw.names().count("omnibase.hard_stop") == n + 1
    assert d.effort_limits()["lift"] == 0.05
    with pytest.raises(InvalidInputError):
        d.set_effort_limit("lift", 1.5)


def test_runstop_during_use_stops_and_raises(hw: Any) -> None:
    d = _connected()
    hw.runstop = True
    assert "runstop" in d.state().faults
    with pytest.raises(RunStopError):
        d.move_by("lift", -0.01)
    assert [a for a, _k in hw.find("lift.move_by")] == [(0.0,)]
    assert hw.names()[-1] == "push_command"


def test_a_joint_that_lost_its_homing_refuses(hw: Any) -> None:
    d = _connected()
    hw.homed = False
    with pytest.raises(NotHomedError):
        d.move_to("lift", 0.4)


def test_client_failure_stops_and_is_a_driver_error(hw: Any, monkeypatch: pytest.MonkeyPatch
                                                    ) -> None:
    d = _connected()

    def boom(*a: Any, **k: Any) -> None:
        raise OSError("socket closed")

    monkeypatch.setattr(d.client.arm, "move_to", boom)
    with pytest.raises(DriverError, match="socket closed"):
        d.move_to("arm", 0.2)
    assert hw.names()[-1] == "push_command" and "omnibase.hard_stop" in hw.names()


def test_wait_until_idle(hw: Any) -> None:
    d = _connected()
    hw.moving = True
    assert d.wait_until_idle(2.0)
    assert hw.find("wait_on_motion_finish")[0] == ((["lift", "arm", "omnibase", "end_of_arm"],),
                                                   {"timeout": 2.0})


def test_velocity_joints(hw: Any) -> None:
    d = _connected()
    d.set_velocity("lift", -0.01)
    assert hw.find("lift.set_velocity")[0][0] == (-0.01,)
    with pytest.raises(UnsupportedCommandError):
        d.set_velocity("gripper", 0.1)


def test_stop_never_raises(hw: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    d = _connected()
    monkeypatch.setattr(d.client.omnibase, "hard_stop", lambda: 1 / 0)
    d.stop()
    assert hw.names()[-1] == "push_command"
    Stretch4Driver().stop()


DOUBLED = {
    "RobotClient": ["__init__", "startup", "stop", "pull_status", "push_command", "is_homed",
                    "home", "is_runstopped", "is_moving", "is_server_active",
                    "wait_on_motion_finish", "set_guarded_contact_sensitivity",
                    "get_guarded_contact_modes"],
    "PrismaticJointClient": ["move_to", "move_by", "set_velocity", "is_homed",
                             "set_guarded_contact_sensitivity"],
    "OmniBaseClient": ["translate_by", "rotate_by", "set_velocity", "hard_stop",
                       "set_guarded_contact_sensitivity"],
    "EndOfArmClient": ["__init__", "move_to", "move_by", "quick_stop", "is_homed"],
    "PowerPeriphClient": ["clear_runstop", "trigger_runstop", "is_runstopped"],
    "ToolJointClient": ["__init__"],
}


def _params(fn: Any) -> list[tuple[str, Any, Any]]:
    return [(p.name, p.kind, p.default) for p in inspect.signature(fn).parameters.values()]


@pytest.mark.skipif(not REAL, reason="hello-robot-stretch4-body is not installed")
def test_double_matches_the_real_signatures() -> None:
    _purge()
    try:
        real = importlib.import_module("stretch4_body.robot.robot_client")
        real_meta = importlib.import_module("stretch4_body.utils.tool_metadata").ToolMetadata
    except Exception as exc:
        pytest.skip(f"hello-robot-stretch4-body does not import here: {exc}")
    _purge()
    sys.path.insert(0, str(FAKE_DIR))
    try:
        fake = importlib.import_module("stretch4_body.robot.robot_client")
        fake_meta = importlib.import_module("stretch4_body.utils.tool_metadata").ToolMetadata
        for cls, methods in DOUBLED.items():
            for m in methods:
                assert _params(getattr(getattr(fake, cls), m)) == _params(
                    getattr(getattr(real, cls), m)), f"{cls}.{m}"
        for m in ("aperture_to_command", "command_to_aperture"):
            assert _params(getattr(fake_meta, m)) == _params(getattr(real_meta, m)), m
        for prop in ("tool_name", "aperture_range", "command_range"):
            assert isinstance(getattr(real_meta, prop), property)
    finally:
        sys.path.remove(str(FAKE_DIR))
        _purge()
