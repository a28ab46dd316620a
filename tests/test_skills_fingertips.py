"""Where the fingertips are after the close, from where they touched and the joints."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from vpec_skills.skills.context import Observation
from vpec_skills.skills.fingertips import FingertipKinematics, tracked_gap
from vpec_skills.types import CameraIntrinsics, Frame, PressureState, RobotState, Track

HOM = np.array([[1000.0, 0, 0], [0, 1000.0, 0], [0, 0, 1.0]])


def _obs(lift: float, gripper: float, tracks: bool = True) -> Observation:
    K = np.array([[500.0, 0, 100], [0, 500.0, 100], [0, 0, 1]])
    left = Track((80.0, 50.0), (0.0, 0.0)) if tracks else None
    right = Track((120.0, 50.0), (0.0, 0.0)) if tracks else None
    state = PressureState(0.0, 2.0, 0.0, 2.0, True, left=left, right=right, homography=HOM)
    robot = RobotState(0.0, {"lift": lift, "gripper": gripper}, {})
    frame = Frame(np.zeros((200, 200, 3), np.uint8), 0.0,
                  intrinsics=CameraIntrinsics(K, width=200, height=200), homography=HOM)
    return Observation(0, 0.0, 1 / 30, frame, None, state, robot, None)


def test_the_tips_rise_with_the_lift_and_close_toward_their_midpoint() -> None:
    k = FingertipKinematics()
    assert k.points(_obs(0.5, 0.04)) is None and k.silhouette(_obs(0.5, 0.04)) is None
    assert not k.anchor(_obs(0.5, 0.04, tracks=False))
    assert k.anchor(_obs(0.5, 0.04))
    p = k.points(_obs(0.55, 0.03))
    assert p is not None
    assert p[:, 2] == pytest.approx([0.05, 0.05])
    assert p[:, 0] == pytest.approx([0.085, 0.115])  # 40 mm apart, 10 mm closed
    closed = k.points(_obs(0.55, -0.018))  # squeezed past touching: at the midpoint
    assert closed is not None and closed[:, 0] == pytest.approx([0.1, 0.1])


def test_the_base_and_the_arm_carry_the_tips_along_the_surface() -> None:
    k = FingertipKinematics()
    assert k.anchor(_obs(0.5, 0.04))
    o = _obs(0.5, 0.04)
    o.robot.positions.update(base=0.01, arm=-0.02)
    p = k.points(o)
    assert p is not None and p[:, 0] == pytest.approx([0.09, 0.13])
    assert p[:, 1] == pytest.approx([0.03, 0.03])


def test_the_pressures_gap_needs_both_tips_seen_this_frame() -> None:
    obs = _obs(0.5, 0.04)
    assert tracked_gap(obs) == pytest.approx(0.04)
    assert tracked_gap(_obs(0.5, 0.04, tracks=False)) is None
    s = obs.state
    late = dataclasses.replace(s, left=dataclasses.replace(s.left, missed=1)) \
        if s.left is not None else s
    assert tracked_gap(dataclasses.replace(obs, state=late)) is None


def test_round_tips_meet_an_object_where_their_rims_first_touch_it() -> None:
    k = FingertipKinematics()
    mask = np.zeros((200, 200), bool)
    mask[45:56, 95:106] = True  # 11 x 11 px square, 1 mm a pixel, on the tips' line
    assert k.span(mask, HOM, 0.0095) is None, "no anchor yet"
    assert k.anchor(_obs(0.5, 0.04))
    assert k.span(mask, HOM, 0.0095) == pytest.approx(0.010, abs=1e-3)
    bar = np.zeros((200, 200), bool)
    for i in range(-30, 31):  # a 1 px line at 45 degrees through the tips' midpoint
        bar[50 + i, 100 + i] = True
    # each rim first touches it off the line, its centre 9.5 (sqrt 2 - 1) mm short of it
    ahead = 0.0095 * (np.sqrt(2) - 1)
    assert k.span(bar, HOM, 0.0095) == pytest.approx(2 * ahead, abs=1e-3)
    thick = np.zeros((200, 200), bool)
    for i in range(-30, 31):
        thick[50 + i, 100 + i - 8:100 + i + 9] = True  # 17 px wide along the tips' line
    assert k.span(thick, HOM, 0.0095) == pytest.approx(0.016 + 2 * ahead, abs=1e-3)
    far = np.zeros((200, 200), bool)
    far[5:8, 95:106] = True  # 43 mm off the line
    assert k.span(far, HOM, 0.0095) is None
