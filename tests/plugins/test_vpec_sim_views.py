"""Drawn viewpoints and table looks: training draws never use what evaluation keeps, evaluation
draws use only that, every camera sees the sensor, and the rig lies in the training envelope."""

from __future__ import annotations

import math

import pytest
from vpec_sim.scene import SENSOR_H, SENSOR_W, CameraSpec, rig_cameras
from vpec_sim.views import (
    ENVELOPE,
    draw_cameras,
    draw_look,
    reserved_azimuth,
    reserved_look,
    sensor_in_view,
)

from vpec_skills.errors import InvalidInputError


def _azimuth(cam: CameraSpec) -> float:
    return math.degrees(math.atan2(cam.pos[1] - cam.target[1], cam.pos[0] - cam.target[0]))


def _elevation(cam: CameraSpec) -> float:
    dx, dy, dz = (p - t for p, t in zip(cam.pos, cam.target, strict=True))
    return math.degrees(math.atan2(dz, math.hypot(dx, dy)))


@pytest.mark.parametrize("poses", ["varied", "unseen"])
def test_drawn_cameras_keep_to_their_side_of_the_reserved_sectors(poses: str) -> None:
    cams = [c for seed in range(60) for c in draw_cameras(seed, 4, poses, 480, 384)]
    assert all(reserved_azimuth(_azimuth(c)) == (poses == "unseen") for c in cams)
    assert all(sensor_in_view(c, 480, 384, ENVELOPE.margin_px) for c in cams)
    lo, hi = ENVELOPE.elevation_deg
    assert all(lo - 1e-6 <= _elevation(c) <= hi + 1e-6 for c in cams)
    assert len({round(_azimuth(c)) for c in cams}) > 20, "they spread"


def test_the_draw_is_seeded() -> None:
    assert draw_cameras(3, 4, "varied", 480, 384) == draw_cameras(3, 4, "varied", 480, 384)
    assert draw_cameras(3, 4, "varied", 480, 384) != draw_cameras(4, 4, "varied", 480, 384)


def test_the_rig_is_a_training_view() -> None:
    for c in rig_cameras():
        assert not reserved_azimuth(_azimuth(c))
        assert sensor_in_view(c, 480, 384, ENVELOPE.margin_px)
        dist = math.dist(c.pos, (SENSOR_W / 2, SENSOR_H / 2, 0.0))
        assert ENVELOPE.distance_m[0] <= dist <= ENVELOPE.distance_m[1]


@pytest.mark.parametrize("surface", ["varied", "unseen"])
def test_drawn_looks_keep_to_their_side_of_the_reserved_looks(surface: str) -> None:
    looks = [draw_look(seed, surface) for seed in range(200)]
    for look in looks:
        t = look["table"]
        assert reserved_look(t["texture"], tuple(t["color"])) == (surface == "unseen")
        assert 0.0 <= t["gloss"] <= 1.0
    values = [max(look["table"]["color"]) for look in looks]
    assert min(values) < 0.25 and max(values) > 0.85, "dark to light"
    assert len({look["table"]["texture"] for look in looks}) >= 2


def test_only_varied_or_unseen_draw() -> None:
    with pytest.raises(InvalidInputError, match="varied or unseen"):
        draw_cameras(0, 1, "rig", 480, 384)
    with pytest.raises(InvalidInputError, match="varied or unseen"):
        draw_look(0, "pad")
