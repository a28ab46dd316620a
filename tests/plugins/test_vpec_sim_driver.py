"""The sim driver through the plugin registry: interface, limits, faults, waiting, penny grasp."""

from __future__ import annotations

import numpy as np
import pytest
from vpec_sim.driver import SimDriver

from vpec_skills.errors import InvalidInputError, RunStopError
from vpec_skills.interfaces import GroundTruthSource, RobotDriver
from vpec_skills.registry import load_driver


def test_loads_through_registry_and_implements_interfaces() -> None:
    drv = load_driver("sim", scene="tendon_table", seed=0)
    assert isinstance(drv, RobotDriver) and isinstance(drv, GroundTruthSource)
    with drv:
        st = drv.state()
        assert set(st.positions) == {"lift", "arm", "base", "wrist_yaw", "gripper"}
        assert st.ok and not st.moving and st.timestamp == 0.0
        lim = drv.joint_limits()
        assert lim["lift"] == (0.0, 1.1) and lim["arm"] == (0.0, 0.52)
        assert all(0 < v <= 1 for v in drv.effort_limits().values())
    drv2 = load_driver("sim", gripper="pneumatic")
    assert isinstance(drv2, SimDriver) and drv2.gripper == "pneumatic"


def test_moves_wait_and_report() -> None:
    drv = SimDriver("tendon_table", seed=0)
    a0 = drv.state().positions["arm"]
    drv.move_by("arm", 0.05)
    drv.move_by("wrist_yaw", 0.3)
    drv.move_to("gripper", 0.07)
    assert drv.state().moving
    assert drv.wait_until_idle(10.0)
    st = drv.state()
    assert st.positions["arm"] == pytest.approx(a0 + 0.05, abs=1e-3)
    assert st.positions["wrist_yaw"] == pytest.approx(0.3, abs=0.02)
    assert st.positions["gripper"] == pytest.approx(0.07, abs=3e-3)
    assert drv.sim_time > 0.3
    drv.move_by("lift", 0.3)
    assert not drv.wait_until_idle(0.5)
    drv.stop()
    assert not drv.state().moving


def test_guarded_contact_fault_and_errors() -> None:
    drv = SimDriver("tendon_table", seed=0)
    drv.set_effort_limit("lift", 0.25)
    drv.move_by("lift", -0.2)
    assert drv.wait_until_idle(6.0)
    drv.step(5)
    st = drv.state()
    assert "lift:effort_limit" in st.faults and not st.ok
    assert st.efforts["lift"] < -0.25
    with pytest.raises(InvalidInputError):
        drv.move_to("elbow", 0.1)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError):
        drv.move_by("lift", float("nan"))
    with pytest.raises(InvalidInputError):
        drv.set_effort_limit("lift", 1.5)
    drv.runstop()
    with pytest.raises(RunStopError):
        drv.move_by("lift", 0.01)
    assert "runstop" in drv.state().faults
    drv.release_runstop()
    drv.clear_faults()
    assert drv.state().ok


def test_velocity_mode() -> None:
    drv = SimDriver("tendon_table", seed=0)
    assert drv.supports_velocity("arm") and not drv.supports_velocity("gripper")
    a0 = drv.state().positions["arm"]
    drv.set_velocity("arm", 0.05)
    drv.step(30)
    assert drv.state().positions["arm"] - a0 == pytest.approx(0.05, abs=0.01)
    drv.set_velocity("arm", 0.0)
    drv.step(10)
    assert not drv.state().moving


@pytest.mark.slow
@pytest.mark.parametrize(("kind", "target"), [("penny", 1.5), ("microsd_card", 1.5),
                                              ("washer", 2.0)])
def test_open_loop_thin_object_grasp_lifts_it(kind: str, target: float) -> None:
    """Scripted with ground truth: press, close while holding ``target`` N, lift 8 cm, hold 2 s.

    The 1 mm washer needs 2 N since friction holds (the no-slip pass): at 1.0-1.5 N a tip
    stuck to the table until its flexure had loaded, then jumped 9 mm over the washer.
    """
    drv = SimDriver(
        {
            "gripper": "tendon",
            "sensor": False,
            "objects": [{"kind": kind, "x": 0.1156, "y": 0.0656}],
            "robot": {"x": 0.1156, "y": 0.0656, "height": 0.04, "gripper": 0.06},
        },
        seed=0,
        latency=0.0,
    )
    assert drv.press_until(target) >= target
    drv.set_speed("gripper", 0.03)
    drv.move_to("gripper", -0.02)
    for _ in range(100):
        drv.step(1)
        f = drv.ground_truth().force
        drv.move_by("lift", float(np.clip(0.00015 * (f - target), -0.0005, 0.0005)))
    rest_z = drv.ground_truth().objects[kind][2]
    drv.move_by("lift", 0.08)
    assert drv.wait_until_idle(5.0)
    drv.advance(2.0)
    gt = drv.ground_truth()
    assert gt.held[kind]
    assert gt.objects[kind][2] > rest_z + 0.05
    assert gt.force == 0.0
    assert drv.state().ok


def test_grasp_preset_lifts_the_penny() -> None:
    """The grasp_penny preset with a cruder script: press 3 N, bang-bang hold, lift."""
    drv = SimDriver("grasp_penny", seed=0, latency=0.0)
    assert drv.press_until(3.0) >= 3.0
    drv.move_to("gripper", -0.02)
    for _ in range(60):
        drv.step(1)
        f = drv.ground_truth().force
        if f < 2.0:
            drv.move_by("lift", -0.0005)
        elif f > 4.0:
            drv.move_by("lift", 0.0005)
    drv.move_by("lift", 0.08)
    drv.wait_until_idle(5.0)
    drv.advance(3.0)
    assert drv.ground_truth().held["penny"]


def test_commands_act_a_latency_later() -> None:
    """The honest clock: a command reaches the world ``latency`` s of sim time after it is sent,
    state() says the robot is moving meanwhile, and stop() drops what is still in flight."""
    from vpec_sim.clock import default_latency

    drv = SimDriver("tendon_table", seed=0, control_rate=30.0)
    assert drv.latency == pytest.approx(default_latency("tendon"))
    lock = SimDriver("tendon_table", seed=0, control_rate=30.0, latency=0.0)
    for d in (drv, lock):
        d.move_by("lift", 0.01)
    goal0 = drv.world.axes["lift"].goal
    assert lock.world.axes["lift"].goal == pytest.approx(goal0 + 0.01)
    assert drv.in_flight == 1 and drv.state().moving
    drv.step(1)
    assert drv.world.axes["lift"].goal == pytest.approx(goal0)
    drv.step(1)
    assert drv.world.axes["lift"].goal == pytest.approx(goal0 + 0.01)
    assert drv.in_flight == 0
    drv.move_by("lift", 0.01)
    drv.stop()
    drv.step(3)
    assert drv.in_flight == 0
    assert drv.world.axes["lift"].goal <= goal0 + 0.01 + 1e-9
    with pytest.raises(InvalidInputError, match="latency"):
        SimDriver("tendon_table", latency=-0.1)
