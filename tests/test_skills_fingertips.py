"""Where the fingertips are after the close, from where they touched and the joints."""

from __future__ import annotations

import numpy as np
import pytest

from vpec_skills.skills.context import Observation
from vpec_skills.skills.fingertips import FingertipKinematics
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
