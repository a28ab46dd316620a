"""The stretch driver against a faithful double of stretch_body 0.7.x (fake_stretch_body/).

The double has stretch_body's module, class and method names and signatures, records each call,
reads HELLO_FLEET_PATH/ID and exits without the YAML files, as the real library does.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from vpec_stretch.driver import StretchDriver
from vpec_stretch.gripper import GRIPPER_MODELS, GripperModel, gripper_model

from vpec_skills.errors import (
    DriverError,
    DriverUnavailableError,
    InvalidInputError,
    NotHomedError,
    RunStopError,
    UnsupportedCommandError,
)
from vpec_skills.interfaces import RobotDriver

FAKE_DIR = Path(__file__).parent / "fake_stretch_body"


def _purge() -> None:
    for name in [m for m in sys.modules if m == "stretch_body" or m.startswith("stretch_body.")]:
        del sys.modules[name]


def _fleet(root: Path, model: str = "SE3", files: bool = True) -> None:
    d = root / "stretch-test-0001"
    d.mkdir(parents=True, exist_ok=True)
    if files:
        (d / "stretch_configuration_params.yaml").write_text(f"robot:\n  model_name: {model}\n")
        (d / "stretch_user_params.yaml").write_text("{}\n")


@pytest.fixture
def fleet(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("HELLO_FLEET_PATH", str(tmp_path))
    monkeypatch.setenv("HELLO_FLEET_ID", "stretch-test-0001")
    return tmp_path


@pytest.fixture
def hw(fleet: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Any]:
    """A fresh fake stretch_body on sys.path, for an SE3 with its YAML files."""
    _fleet(fleet)
    _purge()
    monkeypatch.syspath_prepend(str(FAKE_DIR))
    import stretch_body._fake as fake

    yield fake.reset()
    _purge()


@pytest.fixture
def drv(hw: Any) -> Iterator[StretchDriver]:
    d = StretchDriver()
    d.connect()
    hw.calls.clear()
    yield d
    d.close()


def test_is_a_robot_driver_and_connects(hw: Any) -> None:
    with StretchDriver() as d:
        assert isinstance(d, RobotDriver)
        assert hw.names()[:2] == ["robot.__init__", "robot.startup"]
        st = d.state()
        assert set(st.positions) == {"lift", "arm", "base", "wrist_yaw", "gripper"}
        assert st.positions["lift"] == pytest.approx(0.55)
        assert st.ok
    assert "robot.stop" in hw.names()


def test_close_stops_motion_then_disconnects(drv: StretchDriver, hw: Any) -> None:
    drv.close()
    names = hw.names()
    assert names.index("lift.move_by") < names.index("robot.stop")
    assert hw.find("lift.move_by")[0][0] == (0.0,)
    assert hw.find("arm.move_by")[0][0] == (0.0,)
    assert hw.find("base.translate_by")[0][0] == (0.0,)
    assert ("wrist_yaw", 0.0) in [a for a, _ in hw.find("end_of_arm.move_by")]
    assert names.count("robot.stop") == 1
    drv.close()
    assert hw.names().count("robot.stop") == 1


def test_lift_move_to_is_metres_and_pushed(drv: StretchDriver, hw: Any) -> None:
    drv.move_to("lift", 0.62)
    (args, kw), = hw.find("lift.move_to")
    assert args == (0.62,)
    assert "contact_thresh_pos_N" not in kw
    assert hw.names()[-1].endswith("push_command")
    assert "robot.push_command" in hw.names()
    assert drv.state().positions["lift"] == pytest.approx(0.62)


def test_effort_limit_becomes_contact_threshold_in_effort_percent(
    drv: StretchDriver, hw: Any
) -> None:
    assert drv.effort_limits()["lift"] == pytest.approx(0.39)  # YAML [-10, 69] around 30 % hold
    drv.set_effort_limit("lift", 0.3)
    drv.set_effort_limit("base", 0.25)
    drv.move_by("lift", -0.01)
    drv.move_by("base", 0.05)
    (args, kw), = hw.find("lift.move_by")
    assert args == (-0.01,)
    # the lift holds itself with 1.2 A of 4 A = 30 % effort; limits are centred on that hold
    assert kw["contact_thresh_pos"] == pytest.approx(60.0)
    assert kw["contact_thresh_neg"] == pytest.approx(0.0)
    (bargs, bkw), = hw.find("base.translate_by")
    assert bargs == (0.05,) and bkw["contact_thresh"] == pytest.approx(25.0)
    lim = drv.effort_limits()
    assert lim["lift"] == 0.3 and lim["base"] == 0.25
    assert StretchDriver().effort_limits()["lift"] == 1.0
    assert lim["arm"] == pytest.approx(0.55)
    drv.set_effort_limit("arm", 0.2)
    drv.move_by("arm", 0.01)
    (_, akw), = hw.find("arm.move_by")
    assert (akw["contact_thresh_pos"], akw["contact_thresh_neg"]) == (20.0, -20.0)
    with pytest.raises(InvalidInputError):
        drv.set_effort_limit("arm", 1.5)
    with pytest.raises(InvalidInputError):
        drv.set_effort_limit("arm", 0.0)


def test_arm_move_by_and_speeds(hw: Any) -> None:
    with StretchDriver(speeds={"arm": 0.05, "wrist_yaw": 0.5}) as d:
        d.move_by("arm", 0.02)
        d.move_to("wrist_yaw", 1.0)
        (args, kw), = hw.find("arm.move_by")
        assert args == (0.02,) and kw["v_m"] == 0.05
        (_, ykw), = hw.find("wrist_yaw.move_to")
        assert ykw["v_r"] == 0.5


def test_velocity_modes(drv: StretchDriver, hw: Any) -> None:
    assert drv.supports_velocity("lift") and drv.supports_velocity("base")
    assert not drv.supports_velocity("gripper")
    drv.set_effort_limit("lift", 0.2)
    drv.set_velocity("lift", -0.01)
    (args, kw), = hw.find("lift.set_velocity")
    assert args == (-0.01,) and kw["contact_thresh_neg"] == pytest.approx(10.0)
    drv.set_velocity("base", 0.03)
    (bargs, _), = hw.find("base.set_translate_velocity")
    assert bargs == (0.03,)
    assert hw.names()[-1].endswith("push_command")
    assert drv.state().moving
    assert drv.wait_until_idle(2.0) is False
    assert hw.find("robot.wait_command")[-1][1] == {"timeout": 2.0}
    with pytest.raises(UnsupportedCommandError):
        drv.set_velocity("wrist_yaw", 0.1)


def test_wait_until_idle_after_position_move(drv: StretchDriver, hw: Any) -> None:
    drv.move_to("arm", 0.3)
    assert drv.wait_until_idle(5.0) is True
    assert "robot.wait_command" in hw.names()


def test_base_move_to_uses_odometry_x_and_rotate_by(drv: StretchDriver, hw: Any) -> None:
    drv.robot.base.status["x"] = 0.2
    drv.move_to("base", 0.5)
    (args, _), = hw.find("base.translate_by")
    assert args[0] == pytest.approx(0.3)
    assert drv.state().positions["base"] == pytest.approx(0.5)
    drv.rotate_by(math.pi / 2)
    (rargs, _), = hw.find("base.rotate_by")
    assert rargs == (pytest.approx(math.pi / 2),)


def test_wrist_yaw_radians_through_end_of_arm(drv: StretchDriver, hw: Any) -> None:
    drv.move_to("wrist_yaw", 0.8)
    (args, _), = hw.find("end_of_arm.move_to")
    assert args == ("wrist_yaw", 0.8)
    drv.move_by("wrist_yaw", -0.3)
    assert ("wrist_yaw", -0.3) in [a for a, _ in hw.find("end_of_arm.move_by")]
    assert drv.state().positions["wrist_yaw"] == pytest.approx(0.5)
    lo, hi = drv.joint_limits()["wrist_yaw"]
    assert lo == pytest.approx(-1.39) and hi == pytest.approx(4.42)


def test_gripper_aperture_to_percent_se3(drv: StretchDriver, hw: Any) -> None:
    assert drv.gripper.name == "se3"
    drv.move_to("gripper", 0.045)
    (args, _), = hw.find("end_of_arm.move_to")
    assert args[0] == "stretch_gripper" and args[1] == pytest.approx(35.0)
    assert drv.state().positions["gripper"] == pytest.approx(0.045)
    drv.move_by("gripper", -0.045 - 0.09)
    assert drv.robot.end_of_arm.status["stretch_gripper"]["pos_pct"] == pytest.approx(-70.0)
    lo, hi = drv.joint_limits()["gripper"]
    assert lo == pytest.approx(-100 * 0.09 / 70) and hi == pytest.approx(178 * 0.09 / 70)


def test_gripper_model_auto_re2_clips_to_its_opening(
    fleet: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _fleet(fleet, model="RE2V0")
    _purge()
    monkeypatch.syspath_prepend(str(FAKE_DIR))
    import stretch_body._fake as fake

    hw = fake.reset()
    try:
        with StretchDriver() as d:
            assert d.gripper.name == "re2"
            d.move_to("gripper", 0.2)
            (args, _), = hw.find("end_of_arm.move_to")
            assert args[1] == pytest.approx(54.0)
            assert d.clipped and d.clipped[-1][0] == "gripper"
    finally:
        _purge()


def test_gripper_models_custom_and_stretch_body(hw: Any) -> None:
    with StretchDriver(model={"open_pct": 50, "open_aperture_m": 0.1, "max_open_pct": 60}) as d:
        d.move_to("gripper", 0.05)
        assert hw.find("end_of_arm.move_to")[-1][0][1] == pytest.approx(25.0)
    with StretchDriver(model="stretch_body") as d:
        assert d.gripper.open_pct == 70 and d.gripper.open_aperture_m == 0.09
        assert d.gripper.max_open_pct == 178
    m = GripperModel("x", open_pct=70, open_aperture_m=0.09, max_open_pct=54)
    assert m.aperture_to_pct(m.pct_to_aperture(20.0)) == pytest.approx(20.0)
    assert gripper_model("RE1") is GRIPPER_MODELS["re2"]
    with pytest.raises(InvalidInputError, match="presets"):
        gripper_model("re9")
    with pytest.raises(InvalidInputError):
        GripperModel("bad", open_pct=-1, open_aperture_m=0.1, max_open_pct=50)


def test_state_units_and_faults(drv: StretchDriver) -> None:
    r = drv.robot
    assert drv.state().efforts["lift"] == pytest.approx(0.0)
    r.lift.motor.status["effort_pct"] = -25.0
    r.arm.motor.status["in_guarded_event"] = 1
    r.base.left_wheel.status["in_safety_event"] = 1
    r.end_of_arm.status["stretch_gripper"]["stall_overload"] = 1
    r.end_of_arm.status["wrist_yaw"]["effort"] = 12.0
    st = drv.state()
    assert st.efforts["lift"] == pytest.approx(-0.55)
    assert st.efforts["wrist_yaw"] == pytest.approx(0.12)
    assert {"arm:guarded_contact", "base:safety_event", "gripper:stall_overload"} <= st.faults
    assert not st.ok


def test_effort_over_limit_trips_fault_and_stops_joint(drv: StretchDriver, hw: Any) -> None:
    drv.set_effort_limit("lift", 0.3)
    assert drv.state().ok  # holding against gravity is not over the limit
    assert drv.effort_limits()["lift"] == 0.3
    drv.robot.lift.motor.status["effort_pct"] = -40.0
    st = drv.state()
    assert "lift:effort_limit" in st.faults
    assert hw.find("lift.move_by")[-1][0] == (0.0,)
    drv.robot.lift.motor.status["effort_pct"] = 25.0
    assert "lift:effort_limit" in drv.state().faults
    drv.move_by("lift", 0.01)
    assert "lift:effort_limit" not in drv.state().faults


def test_runstop_at_connect(hw: Any) -> None:
    hw.runstop = True
    d = StretchDriver()
    with pytest.raises(RunStopError, match="run-stopped") as ei:
        d.connect()
    assert "runstop" in ei.value.flags
    assert "robot.stop" in hw.names()


def test_runstop_during_session(drv: StretchDriver, hw: Any) -> None:
    drv.robot.set_runstop(True)
    assert "runstop" in drv.state().faults
    with pytest.raises(RunStopError):
        drv.move_to("lift", 0.7)
    assert hw.find("lift.move_to") == []
    assert hw.find("lift.move_by")[-1][0] == (0.0,)
    with pytest.raises(RunStopError):
        drv.wait_until_idle(1.0)


def test_not_homed_is_an_error(hw: Any) -> None:
    hw.homed = False
    with pytest.raises(NotHomedError, match="stretch_robot_home"):
        StretchDriver().connect()
    assert "robot.stop" in hw.names()
    assert "robot.home" not in hw.names()


def test_home_true_homes(hw: Any) -> None:
    hw.homed = False
    with StretchDriver(home=True) as d:
        assert "robot.home" in hw.names()
        d.move_to("lift", 0.3)


def test_joint_losing_its_homing_is_not_a_silent_noop(drv: StretchDriver, hw: Any) -> None:
    drv.robot.arm.motor.status["pos_calibrated"] = 0
    with pytest.raises(NotHomedError):
        drv.move_by("arm", 0.1)
    assert hw.find("arm.move_by") == []


def test_startup_false_is_an_error(hw: Any) -> None:
    hw.startup_ok = False
    with pytest.raises(DriverError, match="stretch_free_robot_process"):
        StretchDriver().connect()
    assert "robot.stop" in hw.names()


def test_robot_constructor_failure(hw: Any) -> None:
    hw.robot_init_error = OSError("no /dev/hello-pimu")
    with pytest.raises(DriverUnavailableError, match="hello-pimu"):
        StretchDriver().connect()


def test_failing_call_stops_robot_and_raises(drv: StretchDriver, hw: Any) -> None:
    def boom(*a: Any, **k: Any) -> None:
        raise OSError("serial port vanished")

    drv.robot.arm.move_to = boom
    with pytest.raises(DriverError, match="serial port vanished"):
        drv.move_to("arm", 0.2)
    assert hw.find("lift.move_by")[-1][0] == (0.0,)


def test_invalid_targets(drv: StretchDriver) -> None:
    with pytest.raises(InvalidInputError):
        drv.move_to("lift", float("nan"))
    with pytest.raises(InvalidInputError):
        drv.move_to("elbow", 0.1)  # type: ignore[arg-type]
    drv.move_to("lift", 5.0)
    assert drv.clipped[-1] == ("lift", 5.0, 1.1)


def test_package_missing(fleet: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _fleet(fleet)
    _purge()
    monkeypatch.setitem(sys.modules, "stretch_body", None)
    with pytest.raises(DriverUnavailableError, match="stretch_body") as ei:
        StretchDriver().connect()
    assert "pip install" in str(ei.value)


def test_systemexit_at_import_without_yaml(fleet: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _fleet(fleet, files=False)
    _purge()
    monkeypatch.syspath_prepend(str(FAKE_DIR))
    try:
        with pytest.raises(DriverUnavailableError, match=r"stretch_configuration_params\.yaml"):
            StretchDriver(check_fleet=False).connect()
        with pytest.raises(DriverUnavailableError, match=r"stretch_user_params\.yaml"):
            StretchDriver().connect()
    finally:
        _purge()


def test_fleet_variables_unset(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("HELLO_FLEET_PATH", raising=False)
    monkeypatch.delenv("HELLO_FLEET_ID", raising=False)
    with pytest.raises(DriverUnavailableError, match="HELLO_FLEET_PATH and HELLO_FLEET_ID"):
        StretchDriver().connect()


def test_import_keyerror_without_fleet_check(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("HELLO_FLEET_PATH", raising=False)
    monkeypatch.delenv("HELLO_FLEET_ID", raising=False)
    _purge()
    monkeypatch.syspath_prepend(str(FAKE_DIR))
    try:
        with pytest.raises(DriverUnavailableError, match="HELLO_FLEET_PATH"):
            StretchDriver(check_fleet=False).connect()
    finally:
        _purge()


def test_not_connected_errors() -> None:
    d = StretchDriver()
    with pytest.raises(DriverError, match="not connected"):
        d.state()
    d.stop()
    d.close()


def test_loads_through_the_registry(hw: Any) -> None:
    from vpec_skills.registry import load_driver

    d = load_driver("stretch", model="se3")
    assert isinstance(d, StretchDriver)


@pytest.mark.hardware
def test_real_robot_small_lift_move() -> None:
    """On the robot (VPEC_HARDWARE=1): connect, nudge the lift up 1 cm and back, stop."""
    assert os.environ.get("HELLO_FLEET_ID")
    with StretchDriver() as d:
        d.set_effort_limit("lift", 0.5)
        z0 = d.state().positions["lift"]
        d.move_by("lift", 0.01)
        assert d.wait_until_idle(10.0)
        assert d.state().positions["lift"] == pytest.approx(z0 + 0.01, abs=0.003)
        d.move_by("lift", -0.01)
        assert d.wait_until_idle(10.0)
