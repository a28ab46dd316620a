"""Tests of MakeContact and the force hold it regulates with, on the fake world (the sim tests
live in tests/test_skills_sim.py)."""

from __future__ import annotations

import dataclasses
from contextlib import contextmanager

import pytest
from vpec_fake import FakeCamera, FakeDriver, FakeEstimator, FakeWorld, make_context

from vpec_skills.errors import InvalidInputError
from vpec_skills.skills import MakeContact, Reason, SkillContext, Status
from vpec_skills.types import Frame, PressureImage


@pytest.mark.parametrize("controller", ["bangbang", "pi"])
@pytest.mark.parametrize("target", [1.0, 3.0, 5.0])
def test_reaches_target_force(controller: str, target: float) -> None:
    w, _d, ctx = make_context()
    r = MakeContact(target_force=target, tolerance=0.3,
                    force_params={"controller": controller}).run(ctx)
    assert r.status is Status.SUCCEEDED, r.message
    assert abs(w.force() - target) <= 0.3
    assert r.metrics["gt_force"] == pytest.approx(w.force())
    assert r.metrics["time_to_contact"] is not None


def test_estimates_stiffness() -> None:
    _w, _d, ctx = make_context(stiffness=800.0)
    r = MakeContact(target_force=4.0).run(ctx)
    assert r.succeeded
    assert r.metrics["stiffness"] == pytest.approx(800.0, rel=0.1)


def test_no_contact_after_max_descent() -> None:
    w, _d, ctx = make_context(tip_length=0.05)
    r = MakeContact(target_force=2.0, max_descent=0.05).run(ctx)
    assert r.reason is Reason.NO_CONTACT
    assert w.targets["lift"] == pytest.approx(w.lift)


def test_already_in_contact_regulates_down() -> None:
    w, _d, ctx = make_context(lift=0.285)
    assert w.force() == pytest.approx(6.0)
    r = MakeContact(target_force=2.0).run(ctx)
    assert r.succeeded and abs(w.force() - 2.0) <= 0.3


def test_approach_holds_the_lift_while_the_estimate_is_missing() -> None:
    w, _d, ctx = make_context(drop=set(range(5, 12)))
    rows: list[tuple[bool, float]] = []
    ctx.observers.append(lambda obs, row: rows.append((obs.pressure is None, w.lift)))
    r = MakeContact(target_force=2.0).run(ctx)
    assert r.succeeded, r.message
    blind = [z for missing, z in rows[:20] if missing]
    assert len(blind) == 7
    assert max(blind) - min(blind) <= w.lift_speed / w.rate + 1e-9
    seeing = [z for missing, z in rows[12:20]]
    assert seeing[0] - seeing[-1] > 0.001


def test_regulation_holds_the_lift_while_the_estimate_is_missing() -> None:
    """In contact, a frame without an estimate does not move the lift (the filter's prediction
    is not pressed on): TracePath and the grasp regulate through the same ForceRegulator."""
    w, _d, ctx = make_context(lift=0.285, drop=set(range(3, 9)))
    rows: list[tuple[bool, float]] = []
    ctx.observers.append(lambda obs, row: rows.append((obs.pressure is None, w.targets["lift"])))
    r = MakeContact(target_force=2.0).run(ctx)
    assert r.succeeded, r.message
    blind = [z for missing, z in rows[:12] if missing]
    assert len(blind) == 6
    assert max(blind) == pytest.approx(min(blind))
    assert rows[10][1] - rows[0][1] > 0.001


def _phantom_context(force: float) -> tuple[FakeWorld, SkillContext]:
    """A gripper in the air whose estimator sees ``force`` N of pressure (a distractor)."""
    w, ghost = FakeWorld(), FakeWorld()
    ghost.lift = ghost.tip_length - force / ghost.stiffness
    return w, SkillContext(FakeDriver(w), FakeCamera(w), FakeEstimator(ghost))


def test_pressure_without_contact_is_not_success() -> None:
    w, ctx = _phantom_context(3.0)
    r = MakeContact(target_force=3.0).run(ctx)
    assert r.status is Status.FAILED and r.reason is Reason.UNCONFIRMED, r.message
    assert w.force() == 0.0 and r.metrics["felt_force"] == pytest.approx(0.0)


def test_effort_check_can_be_turned_off_and_is_validated() -> None:
    _w, ctx = _phantom_context(3.0)
    assert MakeContact(target_force=3.0, effort_check=0.0).run(ctx).succeeded
    with pytest.raises(InvalidInputError, match="effort_check"):
        MakeContact(target_force=3.0, effort_check=1.5)


def test_real_contact_is_confirmed_by_the_effort() -> None:
    w, _d, ctx = make_context()
    r = MakeContact(target_force=2.0).run(ctx)
    assert r.succeeded
    assert r.metrics["felt_force"] == pytest.approx(w.force(), abs=0.05)


NEAR_TABLE = {"gripper": "tendon", "sensor": False, "robot": {"height": 0.012, "gripper": 0.04}}
"""The tendon gripper 1.2 cm above a plain table (a short approach keeps the tests fast)."""


@contextmanager
def _sim_context(scene: str | dict = NEAR_TABLE):  # type: ignore[no-untyped-def, type-arg]
    """The sim driver and a skill context on it; the camera's renderer is closed afterwards."""
    pytest.importorskip("mujoco")
    from vpec_skills.registry import load_camera, load_driver, load_estimator
    from vpec_skills.skills import SkillContext

    drv = load_driver("sim", scene=scene, seed=0)
    with load_camera("sim", driver=drv, view=0) as cam:
        yield drv, SkillContext(drv, cam, load_estimator("oracle", driver=drv, camera=cam),
                                sense="vision")


@pytest.mark.slow
@pytest.mark.parametrize("target", [1.0, 3.0, 5.0])
def test_sim_reaches_target_with_true_force_within_0p3(target: float) -> None:
    with _sim_context() as (drv, ctx):
        r = MakeContact(target_force=target, tolerance=0.3).run(ctx)
        assert r.succeeded, r.message
        assert abs(drv.ground_truth().force - target) <= 0.3  # type: ignore[attr-defined]
        assert abs(r.metrics["gt_force_error"]) <= 0.3  # type: ignore[arg-type]
        assert drv.state().ok


@pytest.mark.slow
def test_sim_cancel_mid_skill_stops_the_robot() -> None:
    with _sim_context() as (drv, ctx):
        sk = MakeContact(target_force=3.0)
        sk.start(ctx)
        for _ in range(15):
            assert sk.tick() is Status.RUNNING
        assert drv.state().moving
        sk.cancel()
        assert sk.status is Status.CANCELLED
        drv.step(3)  # type: ignore[attr-defined]
        lift = drv.state().positions["lift"]
        drv.step(15)  # type: ignore[attr-defined]
        assert not drv.state().moving
        assert drv.state().positions["lift"] == pytest.approx(lift, abs=1e-4)


@pytest.mark.slow
def test_sim_timeout_returns_timeout() -> None:
    from vpec_skills.skills import Safety

    with _sim_context() as (drv, ctx):
        r = MakeContact(target_force=3.0, safety=Safety(timeout=1.0)).run(ctx)
        assert r.reason is Reason.TIMEOUT
        drv.step(5)  # type: ignore[attr-defined]
        assert not drv.state().moving


@pytest.mark.parametrize("controller", ["bangbang", "pi"])
def test_reaches_target_with_a_stiffness_margin(controller: str) -> None:
    w, _d, ctx = make_context()
    r = MakeContact(target_force=3.0, tolerance=0.3,
                    force_params={"controller": controller, "stiffness_margin": 4.0}).run(ctx)
    assert r.status is Status.SUCCEEDED, r.message
    assert abs(w.force() - 3.0) <= 0.3


def test_stiffness_margin_below_one_is_refused() -> None:
    with pytest.raises(InvalidInputError, match="stiffness_margin"):
        MakeContact(force_params={"stiffness_margin": 0.5})


class _LaggingEstimator(FakeEstimator):
    """Reads the pressure ``lag`` frames late, as a camera and network do."""

    def __init__(self, world: FakeWorld, lag: int) -> None:
        super().__init__(world)
        self.lag = lag
        self.past: list[PressureImage] = []

    def estimate(self, frame: Frame) -> PressureImage:
        assert self.world is not None
        self.past.append(self.world.pressure(frame.timestamp))
        old = self.past[max(0, len(self.past) - 1 - self.lag)]
        return dataclasses.replace(old, timestamp=frame.timestamp)


@pytest.mark.parametrize("stiffness", [400.0, 1500.0, 3000.0])
def test_stiffness_fit_ignores_pairs_past_the_lifts_turn(stiffness: float) -> None:
    w = FakeWorld(stiffness=stiffness)
    ctx = SkillContext(FakeDriver(w), FakeCamera(w), _LaggingEstimator(w, lag=2))
    r = MakeContact(target_force=1.0, tolerance=0.3, effort_check=0.0, timeout=10.0).run(ctx)
    assert r.metrics["stiffness"] == pytest.approx(stiffness, rel=0.35)


class _LateDriver(FakeDriver):
    """A fake driver whose lift commands act ``latency`` s of frame time after they are sent."""

    def __init__(self, world: FakeWorld, latency: float) -> None:
        super().__init__(world)
        self.latency = latency
        self._queue: list[tuple[float, float]] = []

    def move_to(self, joint, value):  # type: ignore[no-untyped-def]
        if joint != "lift":
            return super().move_to(joint, value)
        self._queue.append((self.world.t + self.latency, value))
        return None

    def state(self):  # type: ignore[no-untyped-def]
        while self._queue and self._queue[0][0] <= self.world.t + 1e-9:
            super().move_to("lift", self._queue.pop(0)[1])
        return super().state()


def test_settles_despite_command_latency_where_stepping_on_the_seen_force_overshoots() -> None:
    """0.15 s from frame to command at 12 Hz: the predictor waits for the steps in flight and
    does not overshoot; stepping on the seen force alone (dead_time 0) overshoots 4 N by 0.5 N."""
    peaks = {}
    for dead_time in (None, 0.0):
        w = FakeWorld(stiffness=2000.0, rate=12.0)
        ctx = SkillContext(_LateDriver(w, 0.15), FakeCamera(w), FakeEstimator(w))
        r = MakeContact(target_force=4.0, tolerance=0.3, timeout=20.0,
                        force_params={"dead_time": dead_time, "stiffness": 2000.0}).run(ctx)
        assert r.succeeded, r.message
        peaks[dead_time] = max(row["gt_force"] for row in ctx.trace
                               if row.get("phase") == "regulate")
        if dead_time is None:
            assert abs(w.force() - 4.0) <= 0.1
            assert ctx.latency == pytest.approx(0.15)
    assert peaks[None] <= 4.15
    assert peaks[0.0] > 4.3
