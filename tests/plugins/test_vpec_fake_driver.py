"""The fake driver: commands, state, stop, run-stop, fault hooks and ground truth."""

from __future__ import annotations

import pytest
from vpec_fake.driver import FakeDriver
from vpec_fake.world import FakeWorld

from vpec_skills.errors import EffortLimitError, InvalidInputError, RunStopError
from vpec_skills.faults import driver_faults
from vpec_skills.registry import load_driver


def test_registered_and_built_from_world_fields() -> None:
    d = load_driver("fake", stiffness=123.0)
    assert isinstance(d, FakeDriver) and d.world.stiffness == 123.0


def test_commands_are_recorded_and_move_targets() -> None:
    d = FakeDriver()
    d.move_to("lift", 0.2)
    d.move_by("arm", 0.01)
    assert d.commands == [("move_to", "lift", 0.2), ("move_by", "arm", 0.01)]
    assert d.world.targets["arm"] == pytest.approx(0.06)


def test_stop_holds_every_joint_where_it_is() -> None:
    d = FakeDriver()
    d.move_to("lift", 0.0)
    d.world.step()
    d.stop()
    assert d.world.targets["lift"] == d.world.lift and d.world.stops == 1
    assert not d.state().moving


def test_close_stops() -> None:
    with FakeDriver() as d:
        pass
    assert d.world.stops == 1


def test_runstop_refuses_commands_until_released() -> None:
    d = FakeDriver()
    d.runstop()
    assert "runstop" in d.state().faults
    with pytest.raises(RunStopError):
        d.move_by("lift", -0.01)
    d.release_runstop()
    d.move_by("lift", -0.01)


def test_raise_on_fault_and_clear_faults() -> None:
    w = FakeWorld()
    w.faults.add("lift:effort_limit")
    d = FakeDriver(w, raise_on_fault=True)
    with pytest.raises(EffortLimitError):
        d.state()
    d.clear_faults()
    assert d.state().faults == frozenset()


def test_fault_specs_feed_wrap_faults() -> None:
    d = FakeDriver(faults=[{"kind": "drop", "start": 0.5, "duration": 0.2}])
    (spec,) = driver_faults(d)
    assert spec.kind == "drop" and spec.start == 0.5


def test_state_and_ground_truth_agree_with_the_world() -> None:
    d = FakeDriver(lift=0.29)
    s, gt = d.state(), d.ground_truth()
    assert gt.force == pytest.approx(4.0)
    assert s.efforts["lift"] == pytest.approx(-4.0 / 20.0)
    assert gt.cop == pytest.approx((0.040, 0.050))
    assert d.max_efforts() == {"lift": 20.0}


def test_its_faults_run_through_wrap_faults_and_the_skill_stops() -> None:
    from vpec_fake.camera import FakeCamera
    from vpec_fake.estimator import FakeEstimator

    from vpec_skills.faults import wrap_faults
    from vpec_skills.skills import MakeContact, Reason, SkillContext

    d = FakeDriver(object_xy=None, faults=[{"kind": "effort_trip", "start": 0.5,
                                            "joint": "lift"}])
    drv, cam, est = wrap_faults(d, FakeCamera(driver=d), FakeEstimator(driver=d))
    r = MakeContact(target_force=2.0).run(SkillContext(drv, cam, est))
    assert r.reason is Reason.EFFORT_LIMIT
    assert d.world.stops >= 1


def test_bad_commands_are_refused_and_targets_clipped() -> None:
    d = FakeDriver()
    with pytest.raises(InvalidInputError, match="elbow"):
        d.move_to("elbow", 0.1)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="finite"):
        d.move_by("lift", float("nan"))
    with pytest.raises(InvalidInputError, match=r"\(0, 1\]"):
        d.set_effort_limit("lift", 1.5)
    d.move_to("lift", 5.0)
    assert d.world.targets["lift"] == 1.1
    d.move_by("arm", -1.0)
    assert d.world.targets["arm"] == 0.0


def test_wait_until_idle_steps_the_world_until_the_move_ends() -> None:
    d = FakeDriver()
    d.move_to("lift", 0.36)
    assert d.wait_until_idle(0.5) is False
    assert d.world.t == pytest.approx(0.5)
    assert d.wait_until_idle(5.0) is True
    assert d.world.lift == pytest.approx(0.36) and d.world.t < 1.5
