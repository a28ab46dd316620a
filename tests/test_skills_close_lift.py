"""Tests of the CloseAndLift child skill on the fake world, run by a small parent that presses
first (as a grasp does) and then hands over to it."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
from vpec_fake import FakeWorld, make_context

from vpec_skills.control import ForceParams
from vpec_skills.errors import InvalidInputError
from vpec_skills.skills import MakeContact, Reason, Skill, Status
from vpec_skills.skills.close_lift import (
    CloseAndLift,
    CloseLiftParams,
    Grip,
    StickWatch,
    camera_floor,
)
from vpec_skills.skills.context import Observation
from vpec_skills.skills.held import EmptyClose
from vpec_skills.skills.result import Outcome, fail, succeed


class _PressThenClose(Skill[CloseLiftParams]):
    """Press at 2 N where the fingertips are, then close and lift there."""

    name = "press_then_close"
    Params = CloseLiftParams

    def _begin(self) -> None:
        assert self.ctx is not None and self.ctx.detector is not None
        self.hold = self.force_hold(ForceParams(), self.params.force_tolerance)
        self.touch = self.start_child(MakeContact(target_force=2.0))
        self.closing: CloseAndLift | None = None
        self.phases: list[str] = []

    def _step(self, obs: Observation) -> Outcome | None:
        assert self.ctx is not None and self.ctx.detector is not None
        if self.closing is None:
            step = self.run_child(self.touch, obs)
            if step.succeeded:
                dets = self.ctx.detector.detect(obs.frame)
                where = np.asarray(dets[0].centroid) if dets else None
                self.closing = self.start_child(CloseAndLift(
                    self.hold, self.ctx.detector, where, self.params, self.safety))
            return step.outcome
        step = self.closing.run_for(self, obs)
        self.phases.append(self.phase)
        if step.succeeded:
            return succeed("held") if self.closing.held else fail(Reason.NOT_GRASPED,
                                                                   self.closing.miss)
        return step.outcome


def _run(world: FakeWorld, **kw: Any) -> tuple[_PressThenClose, Any]:
    _w, _d, ctx = make_context(world)
    args: dict[str, Any] = {"press": 2.0, "force_tolerance": 0.4, "lift_height": 0.03,
                            "close_speed": 0.03}
    args.update(kw)
    sk = _PressThenClose(CloseLiftParams(**args))
    return sk, sk.run(ctx)


def test_closes_on_the_object_lifts_it_and_says_held() -> None:
    w = FakeWorld(object_xy=(0.0, 0.0), pinch_tolerance=1.0)
    sk, r = _run(w)
    assert r.status is Status.SUCCEEDED, r.message
    assert w.held and w.object_z > 0.02
    assert sk.closing is not None and sk.closing.held and sk.closing.seen is None
    assert sk.closing.closed_aperture == pytest.approx(w.object_width, abs=1e-3)
    assert sk.phases[0] == "close" and "lift" in sk.phases
    assert [c.skill for c in r.children] == ["make_contact"], "inline: no result of its own"


def test_a_close_beside_the_object_is_seen_on_the_table() -> None:
    w = FakeWorld(object_xy=(0.08, 0.05), pinch_tolerance=0.0)
    sk, r = _run(w)
    assert r.reason is Reason.NOT_GRASPED
    assert sk.closing is not None and not sk.closing.held and sk.closing.seen is not None
    assert "still lies where it was" in sk.closing.miss
    assert w.lift > 0.30 + 0.02, "it lifted before it looked"


def test_the_grip_says_empty_where_the_camera_sees_nothing() -> None:
    w = FakeWorld(object_xy=(0.08, 0.05), pinch_tolerance=0.0)
    empty = EmptyClose(aperture=0.0, effort=1.0, command=0.0)
    sk, r = _run(w, verify_visually=False, empty_close=empty)
    assert r.reason is Reason.NOT_GRASPED
    assert sk.closing is not None and sk.closing.evidence is not None
    assert sk.closing.evidence.grip is False and sk.closing.evidence.vision is None
    assert "closed on nothing: 0.00 mm" in sk.closing.miss


def test_a_collapsed_aperture_fails_before_lifting() -> None:
    w = FakeWorld(object_xy=None)
    lift0 = w.lift
    _sk, r = _run(w, min_held_aperture=0.002)
    assert r.reason is Reason.NOT_GRASPED and "nothing between the fingertips" in r.message
    assert w.targets["lift"] < lift0 + 0.01


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(InvalidInputError, match="lift_height"):
        CloseLiftParams(press=2.0, force_tolerance=0.4, lift_height=0.0)
    with pytest.raises(InvalidInputError, match="close_speed"):
        CloseLiftParams(press=2.0, force_tolerance=0.4, lift_height=0.03, close_speed=0.0)


def test_the_camera_floor_raises_the_force_only_where_the_camera_sees_more() -> None:
    _w, _d, ctx = make_context(FakeWorld())
    obs = ctx.step()
    low = dataclasses.replace(obs.state, force=1.0, contact=True)
    obs = dataclasses.replace(obs, state=low)
    seen = dataclasses.replace(low, force=4.5)
    assert camera_floor(dataclasses.replace(obs, visual=seen)).state.force == 4.5
    lighter = dataclasses.replace(low, force=0.5)
    assert camera_floor(dataclasses.replace(obs, visual=lighter)).state.force == 1.0
    no_touch = dataclasses.replace(seen, contact=False)
    assert camera_floor(dataclasses.replace(obs, visual=no_touch)).state.force == 1.0
    assert camera_floor(dataclasses.replace(obs, visual=None)).state.force == 1.0


def _close_with_camera_over(camera_floor: bool) -> float:
    """The lift's highest point (m) while closing, when the camera sees 3 N more than the
    context's force."""
    w = FakeWorld(object_xy=(0.0, 0.0), pinch_tolerance=1.0)
    _w, _d, ctx = make_context(w)
    sk = _PressThenClose(CloseLiftParams(press=2.0, force_tolerance=0.4, lift_height=0.03,
                                         close_speed=0.03, camera_floor=camera_floor))
    orig = ctx.step
    lifts: list[float] = []

    def step() -> Observation:
        obs = orig()
        if sk.closing is not None and sk.phase == "close":
            lifts.append(w.lift)
            visual = dataclasses.replace(obs.state, force=obs.state.force + 3.0, contact=True)
            obs = dataclasses.replace(obs, visual=visual)
        return obs

    ctx.step = step  # type: ignore[method-assign]
    sk.run(ctx)
    assert lifts
    return max(lifts) - lifts[0]


def test_with_the_camera_floor_the_lift_takes_up_the_press_the_camera_sees() -> None:
    assert _close_with_camera_over(True) > _close_with_camera_over(False) + 0.001


def _watch() -> StickWatch:
    return StickWatch(effort_rise=0.03, pinch_aperture=0.014, max_raise=0.004)


def test_tips_that_slide_with_the_motor_are_free() -> None:
    w = _watch()
    for i in range(10):
        ap = 0.040 - 0.0025 * i
        assert w.update(0.01 + 0.002 * i, ap, 0.060 - 0.002 * i) is Grip.FREE
    assert not w.freed


def test_tips_that_stay_put_while_the_effort_climbs_stick_until_it_falls_back() -> None:
    w = _watch()
    seen = [w.update(0.05 + 0.025 * i, 0.045 - 0.0022 * i, 0.057) for i in range(6)]
    assert seen[:3] == [Grip.FREE] * 3 and seen[4] is Grip.STUCK
    assert w.update(0.15, 0.036, 0.057) is Grip.STUCK and not w.released
    assert w.update(0.02, 0.035, 0.050) is Grip.FREE
    assert w.released and w.freed
    assert w.update(0.03, 0.030, 0.046) is Grip.FREE and not w.released


def test_a_stick_that_does_not_let_go_ends_at_the_raise_limit_without_freeing() -> None:
    w = _watch()
    for i in range(5):
        w.update(0.05 + 0.025 * i, 0.045 - 0.0022 * i, 0.057)
    assert w.state is Grip.STUCK
    w.raised = 0.004
    assert w.update(0.2, 0.036, 0.057) is Grip.FREE and not w.freed


def test_tips_at_the_objects_aperture_pinch_once_they_push_and_stay_pinching() -> None:
    w = _watch()
    assert w.update(0.0, 0.013, 0.044) is Grip.FREE, "at the object but not pushing on it"
    assert w.update(0.04, 0.011, 0.042) is Grip.PINCH
    assert w.update(0.03, 0.006, None) is Grip.PINCH
    assert w.update(0.3, 0.004, 0.070) is Grip.PINCH
    assert w.update(0.01, 0.002, 0.040) is Grip.FREE, "it gave way: not the object"


def test_tips_pushing_wider_than_the_object_are_not_a_pinch() -> None:
    w = _watch()
    assert w.update(0.0, 0.030, 0.05) is Grip.FREE
    assert w.update(0.2, 0.029, 0.05) is Grip.FREE, "stuck needs frames; never a pinch here"


def test_a_closing_effort_that_climbs_with_the_gap_unseen_says_nothing() -> None:
    w = _watch()
    assert all(w.update(0.05 * i, 0.04 - 0.003 * i, None) is Grip.FREE for i in range(8))
    assert w.update(0.5, 0.01, None) is Grip.FREE, "no pinch without the tips seen either"


def test_unsticking_parameters_are_checked() -> None:
    base: dict[str, Any] = {"press": 2.0, "force_tolerance": 0.4, "lift_height": 0.03}
    with pytest.raises(InvalidInputError, match="unstick_effort"):
        CloseLiftParams(**base, unstick_effort=0.0)
    with pytest.raises(InvalidInputError, match="unstick_step"):
        CloseLiftParams(**base, unstick_step=-1e-4)


UNSTICK_WITH_COUPLING = (
    "the unsticking close was built on the fused force that read no press from the close; with "
    "the grip coupling in the fused force (docs/notebook/grip-coupling-2026-12-24.md) it still "
    "sees the cups stick (6 frames) and pinch, and misses this washer on both closes")


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=UNSTICK_WITH_COUPLING)
def test_on_the_sim_the_unsticking_close_frees_stuck_cups_and_takes_a_washer_at_once() -> None:
    """The protocol's washer trial 0 on seed 20261224, which the shipped close misses twice:
    the cups stick, are freed, slide to the washer and pinch it on the first close
    (docs/notebook/grasp-2026-12-24.md)."""
    pytest.importorskip("mujoco")
    from vpec_skills.experiments.common import ReproduceConfig
    from vpec_skills.experiments.grasping import run_trial, trials

    t = next(t for t in trials(ReproduceConfig(seed=20261224), "oracle")
             if t.kind == "washer" and t.index == 0)
    rec = run_trial(dataclasses.replace(t, grasp=(("unstick_effort", 0.03),)))
    assert rec["success"] and rec["attempts"] == 1, rec
    assert rec["close_grip"] == "pinch" and rec["close_stuck_frames"] > 0, rec
