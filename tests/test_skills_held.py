"""The held check's evidence (vpec_skills.skills.held) and GraspSmallObject asking its grip."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest
from vpec_fake import make_context

from vpec_skills.interfaces import ObjectDetector
from vpec_skills.skills import GraspSmallObject, Reason, Status
from vpec_skills.skills.held import (
    EmptyClose,
    LiftWatch,
    collapsed,
    combine,
    grip_says_held,
    measure_empty_close,
    where_it_lay,
)
from vpec_skills.types import Detection, Frame

EMPTY = EmptyClose(aperture=-0.0183, effort=0.14, command=-0.02)


def test_the_grip_says_held_when_stopped_short_or_squeezing() -> None:
    # figures of docs/notebook/grasp-2026-12-23.md: tendon gripper after the lift
    assert grip_says_held(-0.01678, 0.267, EMPTY) is True  # held AA battery
    assert grip_says_held(-0.01768, 0.192, EMPTY) is True  # held cable segment
    assert grip_says_held(-0.01829, 0.142, EMPTY) is False  # closed on nothing
    assert grip_says_held(-0.01908, 0.076, EMPTY) is False
    assert grip_says_held(-0.0183, 0.30, EMPTY) is True  # against a load at the same aperture
    assert grip_says_held(-0.0183, 0.14, None) is None
    # docs/notebook/grasp-2026-12-24.md: a close that ended at a command the gripper reached
    assert grip_says_held(0.02645, 0.0, EMPTY) is False
    assert grip_says_held(0.00204, 0.07, EMPTY) is True  # a washer held on a light squeeze
    no_effort = EmptyClose(aperture=0.0, effort=0.0, command=-0.02)  # the fake rig's gripper
    assert grip_says_held(0.015, 0.0, no_effort) is True


def test_held_only_when_no_sense_says_otherwise() -> None:
    assert combine(-0.0168, 0.27, EMPTY, seen_on_table=False).held
    assert not combine(-0.0168, 0.27, EMPTY, seen_on_table=True).held
    ev = combine(-0.0183, 0.14, EMPTY, seen_on_table=False)
    assert not ev.held and ev.grip is False and ev.vision is None
    assert "closed on nothing: -18.30 mm" in ev.detail
    assert combine(-0.0183, 0.14, None, seen_on_table=False).held  # the camera alone


def test_measure_empty_close_reads_the_closed_gripper_and_puts_it_back() -> None:
    w, d, ctx = make_context()
    lift, ap = w.lift, w.aperture
    e = measure_empty_close(d, -0.02, ctx.camera)
    assert e.aperture == pytest.approx(0.0, abs=1e-4)  # the fake's lower limit
    assert e.command == 0.0
    assert w.lift == pytest.approx(lift, abs=1e-4) and w.aperture == pytest.approx(ap, abs=1e-4)


class _BlindAfter(ObjectDetector):
    """Sees the object in the first ``n`` frames, then never (its image touches the tips)."""

    def __init__(self, inner: ObjectDetector, n: int) -> None:
        self.inner, self.n = inner, n

    def detect(self, frame: Frame) -> list[Detection]:
        self.n -= 1
        return self.inner.detect(frame) if self.n >= 0 else []


def test_a_missed_close_the_camera_cannot_see_is_not_claimed_held() -> None:
    def grasp(**kw: Any) -> Any:
        w, d, ctx = make_context(pinch_tolerance=0.0)
        assert ctx.detector is not None
        det = _BlindAfter(ctx.detector, 3)
        r = GraspSmallObject(det, force=2.0, radius=3.0, hold_time=1.0, attempts=1,
                             **kw).run(ctx)
        return w, d, r

    w, _d, r = grasp()
    assert r.status is Status.SUCCEEDED and not w.held  # one picture believed it held
    _w, d, ctx = make_context()
    w, d, r = grasp(empty_close=measure_empty_close(d, -0.02, ctx.camera))
    assert r.reason is Reason.NOT_GRASPED and not w.held
    assert "closed on nothing" in r.message and "held_evidence" in r.metrics


def test_collapsed_only_at_or_below_a_calibrated_aperture() -> None:
    assert collapsed(0.002, 0.002) and collapsed(0.001, 0.002)
    assert not collapsed(0.003, 0.002) and not collapsed(-0.5, None)


def test_where_it_lay_finds_the_object_only_near_where_it_was() -> None:
    w, _d, ctx = make_context()
    assert ctx.detector is not None
    frame = ctx.camera.read()
    seen = ctx.detector.detect(frame)[0]
    at = np.asarray(seen.centroid)
    assert where_it_lay(ctx.detector, frame, at, None, None) is not None
    assert where_it_lay(ctx.detector, frame, at, "penny", 5.0) is not None
    assert where_it_lay(ctx.detector, frame, at + 100.0, None, 25.0) is None
    assert where_it_lay(ctx.detector, frame, at + 100.0, None, None) is not None  # anywhere
    assert where_it_lay(ctx.detector, frame, at, "screw", None) is None
    assert where_it_lay(ctx.detector, frame, None, None, None) is None
    w.object_xy = None  # gone from the table
    assert where_it_lay(ctx.detector, ctx.camera.read(), at, None, None) is None


def _watch(obj_path: Sequence[tuple[float, float] | None]) -> bool | None:
    """Fingertips' image rising 4 px a frame from (100, 100); the object's as given."""
    w = LiftWatch(np.array([100.0, 110.0]))
    for k, obj in enumerate(obj_path):
        w.see(None if obj is None else np.array(obj), np.array([100.0, 100.0 - 4.0 * k]))
    return w.moved_with()


def test_the_lift_watch_tells_carried_from_left_behind() -> None:
    carried = [(100.0, 110.0 - 4.0 * k) for k in range(6)]
    assert _watch(carried) is True
    left = [(100.0, 110.0)] * 6
    assert _watch(left) is False
    assert _watch([(100.0, 110.0), None, None, None, None, None]) is None, "seen too early"
    assert _watch([None] * 6) is None
    assert _watch([(100.0, 110.0)] * 3) is None, "the fingertips barely moved"
    assert _watch([(100.0, 110.0 - 1.0 * k) for k in range(6)]) is None, "neither"


def test_combine_weighs_the_lift_watch() -> None:
    assert combine(-0.01678, 0.267, EMPTY, False, True).held
    ev = combine(-0.01678, 0.267, EMPTY, False, False)
    assert not ev.held and ev.vision is False and "stayed on the table" in ev.detail
    assert combine(-0.0183, 0.14, EMPTY, False, True).held is False, "the grip still vetoes"
