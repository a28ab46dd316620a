"""Tests of GraspSmallObject on the fake world."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import pytest
from vpec_fake import FakeWorld, make_context

from vpec_skills.errors import InvalidInputError
from vpec_skills.skills import GraspSmallObject, Reason, Status
from vpec_skills.types import PressureImage


@dataclass
class _PushingTips(FakeWorld):
    """Closing fingertips dip toward the table (the tendon gripper's arc): ``dip`` m per m."""

    dip: float = 0.2

    def tip_z(self) -> float:
        return super().tip_z() - self.dip * max(0.0, 0.030 - self.aperture)


def test_grasp_lifts_and_holds() -> None:
    w, _d, ctx = make_context(friction=0.8, base_scale=0.9)
    r = GraspSmallObject(force=2.0, radius=3.0, lift_height=0.03, hold_time=2.0).run(ctx)
    assert r.status is Status.SUCCEEDED, r.message
    assert w.held and w.object_z > 0.02
    assert r.metrics["gt_held"] is True
    assert [c.skill for c in r.children] == ["make_contact", "probe_jacobian"]
    assert {"detect", "contact", "probe", "servo", "close", "lift", "hold"} <= {
        row.get("phase") for row in r.trace
    }


def test_no_object() -> None:
    w, _d, ctx = make_context(object_xy=None)
    r = GraspSmallObject(force=2.0, touch_to_look=False).run(ctx)
    assert r.reason is Reason.NO_OBJECT and w.stops == 1
    # by default it touches the table first (to see where its fingertips are) and looks again
    w, _d, ctx = make_context(object_xy=None)
    r = GraspSmallObject(force=2.0).run(ctx)
    assert r.reason is Reason.NO_OBJECT and w.stops >= 1
    assert [c.skill for c in r.children] == ["make_contact"]
    assert r.metrics["phase_reached"] == "detect"


def test_not_grasped_when_the_pinch_misses() -> None:
    w, _d, ctx = make_context(pinch_tolerance=0.0)
    r = GraspSmallObject(force=2.0, radius=3.0, hold_time=1.0).run(ctx)
    assert r.reason is Reason.NOT_GRASPED and not w.held


def _pushed_aside(dx: float, **grasp: object) -> Reason:
    """The closing tips miss the object and push it ``dx`` m aside, where it stays."""
    w, _d, ctx = make_context(pinch_tolerance=0.0)

    def push(obs: object, row: dict[str, Any]) -> None:
        if row.get("phase") == "lift" and w.object_xy is not None and not w.held:
            w.object_xy = (0.080 + dx, 0.050)

    ctx.observers.append(push)
    return GraspSmallObject(force=2.0, radius=3.0, hold_time=1.0, **grasp).run(ctx).reason  # type: ignore[arg-type]


def test_an_object_pushed_aside_is_not_taken_for_held() -> None:
    assert _pushed_aside(0.04) is Reason.NOT_GRASPED
    assert _pushed_aside(0.04, drop_zone_px=25.0) is Reason.OK


def test_dropped_during_hold() -> None:
    w, _d, ctx = make_context()

    def slip_out(obs: object, row: dict[str, Any]) -> None:
        if row.get("phase") == "hold" and w.held:
            w.held = False

    ctx.observers.append(slip_out)
    r = GraspSmallObject(force=2.0, radius=3.0, hold_time=2.0).run(ctx)
    assert r.reason is Reason.DROPPED


def test_needs_a_detector() -> None:
    _w, _d, ctx = make_context(detector=False)
    r = GraspSmallObject(force=2.0).run(ctx)
    assert r.reason is Reason.BAD_INPUT and "detector" in r.message


def _sim_grasp(kind: str, hold_time: float = 5.0, rate: float = 30.0,  # type: ignore[no-untyped-def]
               observer=None):
    pytest.importorskip("mujoco")
    from vpec_skills.cli.run_cmd import default_scene
    from vpec_skills.registry import load_camera, load_detector, load_driver, load_estimator
    from vpec_skills.skills import SkillContext

    drv = load_driver("sim", scene=default_scene("grasp", kind), seed=0, control_rate=rate)
    with load_camera("sim", driver=drv, view=0) as cam:
        est = load_estimator("oracle", driver=drv, camera=cam)
        ctx = SkillContext(drv, cam, est, load_detector("color", preset=kind), sense="vision")
        if observer is not None:
            ctx.observers.append(lambda obs, row: observer(drv, row))
        r = GraspSmallObject(force=3.0, radius=4.0, lift_height=0.05, hold_time=hold_time).run(ctx)
    return drv, r


def _penny_below_tips(drv) -> float:  # type: ignore[no-untyped-def]
    """How far (m) the penny's centre lies below the fingertips' midpoint, in the palm frame."""
    w = drv.world
    d = w.data
    rel = d.xpos[w.model.body(w.info.object_bodies["penny"]).id] - w.tip_positions().mean(0)
    return -float((d.xmat[w._palm].reshape(3, 3).T @ rel)[2])


@pytest.mark.slow
def test_sim_grasp_holds_the_penny_for_a_minute() -> None:
    held: list[bool] = []
    below: list[float] = []

    def watch(drv, row: dict[str, Any]) -> None:  # type: ignore[no-untyped-def]
        if row.get("phase") == "hold":
            held.append(bool(drv.ground_truth().held["penny"]))
            below.append(_penny_below_tips(drv))

    _drv, r = _sim_grasp("penny", hold_time=60.0, rate=12.0, observer=watch)
    assert r.succeeded, r.message
    assert len(held) >= 60 * 12 and all(held)
    assert abs(below[-1] - below[0]) < 0.25e-3, "the pinched penny creeps through the cups"


@pytest.mark.slow
def test_sim_grasp_reports_dropped_the_frame_the_world_does() -> None:
    lost: list[int] = []
    frames: list[int] = []

    def slip(drv, row: dict[str, Any]) -> None:  # type: ignore[no-untyped-def]
        if row.get("phase") != "hold":
            return
        frames.append(len(frames))
        m = drv.world.model
        if len(frames) == 12:
            obj = {m.geom(g).id for g in drv.world.info.object_geoms["penny"]}
            for p in range(m.npair):
                if int(m.pair_geom1[p]) in obj or int(m.pair_geom2[p]) in obj:
                    m.pair_friction[p, :2] = 0.001
        if not drv.ground_truth().held["penny"] and not lost:
            lost.append(frames[-1])

    _drv, r = _sim_grasp("penny", hold_time=10.0, rate=12.0, observer=slip)
    assert r.reason is Reason.DROPPED, r.message
    assert lost and abs(frames[-1] - lost[0]) <= 1


@pytest.mark.slow
def test_sim_grasp_lifts_and_holds_the_penny() -> None:
    drv, r = _sim_grasp("penny", hold_time=3.0)
    assert r.succeeded, r.message
    gt = drv.ground_truth()
    assert gt.held["penny"] and gt.objects["penny"][2] > 0.03
    assert r.metrics["gt_held"] is True
    assert drv.state().ok


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["washer", "microsd_card"])
def test_sim_grasp_thin_objects(kind: str) -> None:
    drv, r = _sim_grasp(kind, hold_time=2.0)
    assert r.succeeded, r.message
    gt = drv.ground_truth()
    assert gt.held[kind] and gt.objects[kind][2] > 0.03


def test_closing_is_paced_so_the_lift_takes_up_the_push() -> None:
    def grasp(close_speed: float | None) -> tuple[Reason, float]:
        w, _d, ctx = make_context(_PushingTips(grip_speed=0.2, lift_speed=0.01, dip=0.6))
        peak: list[float] = []
        ctx.observers.append(lambda obs, row: peak.append(w.force()))
        r = GraspSmallObject(force=2.0, radius=3.0, hold_time=1.0, max_force=6.0,
                             close_speed=close_speed).run(ctx)
        return r.reason, max(peak)

    reason, peak = grasp(0.03)
    assert reason is Reason.OK and peak < 3.5
    reason, peak = grasp(None)
    assert reason in (Reason.EFFORT_LIMIT, Reason.FORCE_LIMIT) and peak > 5.0


def test_close_speed_must_be_positive() -> None:
    with pytest.raises(InvalidInputError, match="close_speed"):
        GraspSmallObject(close_speed=0.0)


@dataclass
class _StuckWhileOverread(FakeWorld):
    """For the first ``frames`` frames of the close the fingertips stick to the table (friction
    under the pressing tips), and from its ``overread``-th frame on the estimate reads ``extra``
    N over the truth, so the closing waits with the command ahead of the tips."""

    frames: int = 16
    overread: int = 4
    extra: float = 3.0
    closing: int = 0

    def step(self) -> None:
        held = self.aperture
        super().step()
        if 0 < self.closing <= self.frames:
            self.aperture = held

    def pressure(self, timestamp: float) -> PressureImage:
        pimg = super().pressure(timestamp)
        if self.overread <= self.closing <= self.frames and pimg.force > 0:
            gain = (pimg.force + self.extra) / pimg.force
            return dataclasses.replace(pimg, pressure=pimg.pressure * gain)
        return pimg


def test_a_close_paused_on_the_force_is_not_taken_for_closed() -> None:
    w = _StuckWhileOverread()
    _w, _d, ctx = make_context(w)

    def count(obs: object, row: dict[str, Any]) -> None:
        if row.get("phase") == "close":
            w.closing += 1

    ctx.observers.append(count)
    r = GraspSmallObject(force=2.0, radius=3.0, hold_time=1.0).run(ctx)
    assert w.closing > w.frames
    assert r.status is Status.SUCCEEDED, r.message
    assert w.held


@dataclass
class _PushedAsideOnce(FakeWorld):
    """The first close nudges the object ``push`` m along the base axis just before the
    fingertips reach it (a tip that sticks and jumps on the table), so that close misses."""

    push: float = 0.012
    pushes: int = 0

    def _pinch(self, f: float) -> None:
        if (not self.held and not self.pushes and self.object_xy is not None
                and self.aperture <= self.object_width + 0.004):
            self.pushes += 1
            self.object_xy = (self.object_xy[0] + self.push, self.object_xy[1])
        super()._pinch(f)


def test_a_missed_close_reopens_finds_the_object_again_and_grasps_it() -> None:
    w = _PushedAsideOnce()
    _w, _d, ctx = make_context(w)
    r = GraspSmallObject(force=2.0, radius=3.0, hold_time=1.0).run(ctx)
    assert r.status is Status.SUCCEEDED, r.message
    assert w.pushes == 1 and w.held
    assert r.metrics["attempts"] == 2
    phases = [row.get("phase") for row in r.trace]
    reopen = phases.index("reopen")
    assert phases[reopen:].count("close") > 0 and "probe" not in phases[reopen:]
    assert "detect" not in phases[reopen:], "found again before opening, from the lifted view"


def test_a_single_attempt_ends_not_grasped_when_the_close_misses() -> None:
    w = _PushedAsideOnce()
    _w, _d, ctx = make_context(w)
    r = GraspSmallObject(force=2.0, radius=3.0, hold_time=1.0, attempts=1).run(ctx)
    assert r.reason is Reason.NOT_GRASPED, r.message
    assert "reopen" not in [row.get("phase") for row in r.trace]
    assert w.targets["lift"] == pytest.approx(w.lift, abs=1e-9)


def test_attempts_must_be_at_least_one() -> None:
    with pytest.raises(InvalidInputError, match="attempts"):
        GraspSmallObject(attempts=0)


def test_grasp_sizes_its_force_steps_with_a_margin() -> None:
    from vpec_skills.skills.grasp import STIFFNESS_MARGIN, GraspParams

    assert STIFFNESS_MARGIN > 1.0
    assert GraspParams().force_params.stiffness_margin == STIFFNESS_MARGIN


def test_a_hold_longer_than_the_budget_does_not_time_out() -> None:
    _w, _d, ctx = make_context(FakeWorld())
    r = GraspSmallObject(force=2.0, radius=3.0, hold_time=20.0, timeout=15.0).run(ctx)
    assert r.status is Status.SUCCEEDED, r.message
    assert r.duration > 20.0


BAR: dict[str, Any] = {"object_length": 0.04, "object_width": 0.008}
"""A 40 x 8 mm bar: longer than the 30 mm fingertips' opening, pinched only across."""


def test_a_bar_along_the_closing_axis_is_turned_across_and_held() -> None:
    w, _d, ctx = make_context(object_yaw=0.1, **BAR)
    r = GraspSmallObject(force=2.0, radius=3.0, lift_height=0.03, hold_time=1.0).run(ctx)
    assert r.status is Status.SUCCEEDED, r.message
    assert w.held and r.metrics["wrist_turns"] == 1
    assert "align" in {row.get("phase") for row in r.trace}
    # -1.47 rad lies past the wrist's lower limit (-1.4): the same axis half a turn on
    assert w.wrist_yaw == pytest.approx(0.1 + math.pi / 2, abs=0.05)


def test_without_the_turn_the_bar_is_not_pinched() -> None:
    w, _d, ctx = make_context(object_yaw=0.1, **BAR)
    r = GraspSmallObject(force=2.0, radius=3.0, lift_height=0.03, hold_time=1.0,
                         align_elongation=None).run(ctx)
    assert r.reason is Reason.NOT_GRASPED and not w.held
    assert "wrist_turns" not in r.metrics and w.wrist_yaw == 0.0


def test_a_wrist_that_turns_the_other_way_is_corrected_by_a_second_turn() -> None:
    w, _d, ctx = make_context(object_yaw=0.7, yaw_sense=-1.0, **BAR)
    r = GraspSmallObject(force=2.0, radius=3.0, lift_height=0.03, hold_time=1.0).run(ctx)
    assert r.status is Status.SUCCEEDED, r.message
    assert w.held and r.metrics["wrist_turns"] == 2


def test_a_bar_already_across_is_not_turned() -> None:
    w, _d, ctx = make_context(object_yaw=math.pi / 2 - 0.1, **BAR)
    r = GraspSmallObject(force=2.0, radius=3.0, lift_height=0.03, hold_time=1.0).run(ctx)
    assert r.status is Status.SUCCEEDED, r.message
    assert "align" not in {row.get("phase") for row in r.trace} and w.wrist_yaw == 0.0


@pytest.mark.parametrize("bad", [{"align_elongation": 1.0}, {"align_tolerance": 0.0},
                                 {"align_tolerance": 2.0}, {"align_clearance": 0.0},
                                 {"align_turns": 0}, {"align_timeout": -1.0}])
def test_bad_align_parameters_are_refused(bad: dict[str, Any]) -> None:
    with pytest.raises(InvalidInputError, match="align"):
        GraspSmallObject(**bad)


@pytest.mark.parametrize("bad", [0.0, -1.0])
def test_a_bad_blind_after_is_refused(bad: float) -> None:
    with pytest.raises(InvalidInputError, match="blind_after"):
        GraspSmallObject(blind_after=bad)


def test_a_press_that_shows_the_fingertips_never_steps_aside() -> None:
    _w, _d, ctx = make_context()
    r = GraspSmallObject(force=2.0, radius=4.0, lift_height=0.02, hold_time=0.5,
                         blind_after=4.0).run(ctx)
    assert r.succeeded and "blind_steps" not in r.metrics
    assert "step_aside" not in {row.get("phase") for row in r.trace}


@dataclass
class _CaughtLift(FakeWorld):
    """Once the fingertips have pressed, the lift cannot rise more than 2 mm above the table."""

    pressed: bool = False

    def step(self) -> None:
        super().step()
        self.pressed = self.pressed or self.force() > 0
        if self.pressed:
            self.lift = min(self.lift, self.tip_length + 0.002)


def test_a_lift_that_does_not_rise_to_turn_times_out_and_stops() -> None:
    w, _d, ctx = make_context(_CaughtLift(object_yaw=0.1, **BAR))
    r = GraspSmallObject(force=2.0, radius=3.0, hold_time=1.0, align_timeout=1.0).run(ctx)
    assert r.reason is Reason.TIMEOUT and "turn the wrist" in r.message
    assert w.stops >= 1 and w.wrist_yaw == 0.0


@pytest.mark.slow
def test_a_fingertip_resting_on_the_tape_roll_steps_aside_and_the_grasp_holds() -> None:
    """Seed 20270107, tape roll trial 3: the first touch rests a fingertip on the roll, the
    pressure then shows no fingertip, and the probe ran out its 40 s (``TIMEOUT``) before the
    blind press's step aside (docs/notebook/grasp-2026-12-24c.md, sections 3-4)."""
    pytest.importorskip("mujoco")
    from vpec_skills.experiments import grasping
    from vpec_skills.experiments.common import ReproduceConfig

    t = next(t for t in grasping.trials(ReproduceConfig(seed=20270107), "oracle")
             if t.kind == "tape_roll" and t.index == 3)
    r = grasping.run_trial(dataclasses.replace(t, grasp=(("blind_after", 4.0),)))
    assert r["blind_steps"] >= 1
    assert r["success"] and r["gt_held"], r["message"]
