"""Tests of the wrist's turn across an elongated object (vpec_skills.skills.align)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from vpec_skills.skills.align import YawAlign, fold, object_axis, tips_axis, turn_across

MM = np.diag([1000.0, 1000.0, 1.0])
"""A surface -> image homography of 1 px per mm."""


def _bar(angle: float, length: float = 50.0, width: float = 14.0) -> np.ndarray:
    """A (200, 200) mask of a ``length`` x ``width`` px bar at ``angle`` (rad), centred."""
    mask = np.zeros((200, 200), np.uint8)
    box = cv2.boxPoints(((100.0, 100.0), (length, width), math.degrees(angle)))
    cv2.fillConvexPoly(mask, np.round(box).astype(np.int32), 1)
    return mask.astype(bool)


def _tips(angle: float, gap: float = 0.045) -> np.ndarray:
    d = 0.5 * gap * np.array([math.cos(angle), math.sin(angle)])
    return np.array([0.1 + d, 0.1 - d])


@pytest.mark.parametrize(("angle", "folded"), [
    (0.0, 0.0), (math.pi, 0.0), (math.pi / 2, math.pi / 2), (-math.pi / 2, math.pi / 2),
    (2.0, 2.0 - math.pi), (-2.0, math.pi - 2.0), (7.0, 7.0 - 2 * math.pi)])
def test_fold_puts_an_axis_in_the_half_turn(angle: float, folded: float) -> None:
    assert fold(angle) == pytest.approx(folded)


@pytest.mark.parametrize("angle", [0.0, 0.4, -1.2, 1.5])
def test_object_axis_is_the_bar_s_long_axis(angle: float) -> None:
    axis = object_axis(_bar(angle), MM)
    assert axis is not None
    assert abs(fold(axis[0] - angle)) < 0.03
    assert axis[1] == pytest.approx(50 / 14, rel=0.1)


def test_object_axis_of_a_disc_is_not_elongated_and_a_speck_says_nothing() -> None:
    disc = np.zeros((200, 200), np.uint8)
    cv2.circle(disc, (100, 100), 10, 1, -1)
    axis = object_axis(disc.astype(bool), MM)
    assert axis is not None and axis[1] < 1.1
    speck = np.zeros((200, 200), bool)
    speck[100, 100:103] = True
    assert object_axis(speck, MM) is None


def test_turn_across_is_the_shortest_turn_to_perpendicular() -> None:
    assert abs(turn_across(0.0, 0.0)) == pytest.approx(math.pi / 2)
    assert turn_across(0.0, 0.3) == pytest.approx(0.3 + math.pi / 2 - math.pi)
    assert turn_across(0.3, math.pi / 2 + 0.3) == pytest.approx(0.0)
    assert tips_axis(_tips(0.7)) == pytest.approx(0.7)


def test_an_elongated_object_along_the_closing_axis_is_turned_across() -> None:
    align = YawAlign(elongation=1.6, tolerance=0.26)
    turn = align.turn(_tips(0.2), _bar(0.3), MM)
    assert turn is not None and turn == pytest.approx(0.1 - math.pi / 2, abs=0.03)
    # the tips turned as asked: across now, no second turn, the sense kept
    assert align.turn(_tips(0.2 + turn), _bar(0.3), MM) is None
    assert align.sense == 1.0 and align.done == 1


def test_a_wrist_that_turns_the_other_way_is_learned_and_corrected() -> None:
    align = YawAlign(elongation=1.6, tolerance=0.26)
    first = align.turn(_tips(0.0), _bar(0.6), MM)
    assert first is not None
    second = align.turn(_tips(-first), _bar(0.6), MM)
    assert align.sense == -1.0 and second is not None
    assert abs(fold(-first - second - (0.6 + math.pi / 2))) < 0.05
    assert align.turn(_tips(-first - second), _bar(0.6), MM) is None


def test_nothing_to_turn_for() -> None:
    align = YawAlign(elongation=1.6, tolerance=0.26, turns=1)
    disc = np.zeros((200, 200), np.uint8)
    cv2.circle(disc, (100, 100), 10, 1, -1)
    assert align.turn(_tips(0.0), disc.astype(bool), MM) is None
    assert align.turn(_tips(0.0), None, MM) is None
    assert align.turn(_tips(0.0), _bar(math.pi / 2 + 0.2), MM) is None
    assert align.turn(_tips(0.0), _bar(0.0), MM) is not None
    assert align.turn(_tips(0.0), _bar(0.0), MM) is None


def test_a_near_quarter_turn_keeps_the_sense() -> None:
    """Turned 0.18 rad past a 1.41 rad ask reads, as an axis, like the ask the other way."""
    align = YawAlign(elongation=1.6, tolerance=0.26)
    first = align.turn(_tips(-0.15), _bar(-0.31), MM)
    assert first is not None and first == pytest.approx(1.41, abs=0.05)
    align.turn(_tips(-0.15 + first + 0.18), _bar(-0.31), MM)
    assert align.sense == 1.0
