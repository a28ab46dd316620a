"""Viewpoints and table looks a campaign draws per sequence, and those kept for evaluation.

A user places the camera wherever the robot allows and works on whatever table the lab has.
A campaign that records ``poses="varied"`` draws each sequence's cameras from
:data:`ENVELOPE` (azimuth around the sensor, elevation, distance, a look-at point jittered
around the workspace, a field of view from a range), never inside the
:data:`RESERVED_AZIMUTHS_DEG` sectors; ``poses="unseen"`` draws them only inside those sectors,
so no evaluation pose is a training pose by construction. Table looks likewise:
``surface="varied"`` draws texture, colour (dark to light, saturated ones included) and gloss,
never the :data:`RESERVED_TEXTURE` nor a saturated colour of the :data:`RESERVED_HUES_DEG`;
``surface="unseen"`` draws only looks that hold one or both.
"""

from __future__ import annotations

import colorsys
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from vpec_sim.scene import SENSOR_H, SENSOR_W, CameraSpec
from vpec_skills.errors import InvalidInputError

POSES = ("rig", "varied", "unseen")
SURFACES = ("pad", "table", "varied", "unseen")


@dataclass(frozen=True)
class ViewEnvelope:
    """Where a drawn camera may stand (degrees, metres; uniform draws).

    Attributes:
        azimuth_deg: around the sensor's centre from +x towards +y; the robot stands at -90.
        elevation_deg: above the table, seen from the look-at point.
        distance_m: from the look-at point.
        look_at_jitter_m: the look-at point's offset from the sensor's centre, per axis.
        fovy_deg: vertical field of view.
        margin_px: the sensor's corners lie at least this far inside the image.
    """

    azimuth_deg: tuple[float, float] = (-60.0, 240.0)
    elevation_deg: tuple[float, float] = (30.0, 65.0)
    distance_m: tuple[float, float] = (0.45, 0.75)
    look_at_jitter_m: float = 0.025
    fovy_deg: tuple[float, float] = (28.0, 45.0)
    margin_px: float = 8.0


ENVELOPE = ViewEnvelope()
"""The rig's cameras (azimuths 140, 40, 215, -35; elevation 41-44; 0.54-0.62 m; 30 deg) lie
inside it; the robot's own side (azimuths 240-300) is left out, where the mast would block it."""
RESERVED_AZIMUTHS_DEG = ((75.0, 105.0), (165.0, 190.0))
"""Azimuth sectors only evaluation draws from: straight across from the robot, and from the
sensor's left end; no rig camera lies in them."""
RESERVED_TEXTURE = "patterned"
"""The table texture only evaluation looks use."""
TRAIN_TEXTURES = ("plain", "wood", "checker", "noise")
RESERVED_HUES_DEG = (190.0, 250.0)
"""Saturated colours of these hues (blues) are only evaluation looks."""
SATURATED = 0.35
"""Saturation from which a colour counts as saturated."""
GLOSS = (0.0, 1.0)
VALUE = (0.12, 0.95)
"""Colour value (HSV), dark to light."""
MAX_DRAWS = 200


def reserved_azimuth(az_deg: float) -> bool:
    """Whether azimuth ``az_deg`` lies in a reserved sector."""
    a = (az_deg + 180.0) % 360.0 - 180.0
    return any(lo <= a <= hi or lo <= a + 360.0 <= hi for lo, hi in RESERVED_AZIMUTHS_DEG)


def _look_at_rotation(pos: np.ndarray, target: np.ndarray) -> np.ndarray:
    f = target - pos
    f /= np.linalg.norm(f)
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    return np.stack([right, -up, f])


def sensor_in_view(cam: CameraSpec, width: int, height: int, margin_px: float) -> bool:
    """Whether the sensor's four corners project inside the image, ``margin_px`` in."""
    pos, target = np.asarray(cam.pos, float), np.asarray(cam.target, float)
    R = _look_at_rotation(pos, target)
    f = 0.5 * height / math.tan(math.radians(cam.fovy) / 2)
    corners = np.array([[0, 0, 0], [SENSOR_W, 0, 0], [0, SENSOR_H, 0], [SENSOR_W, SENSOR_H, 0]])
    c = (corners - pos) @ R.T
    if (c[:, 2] <= 0).any():
        return False
    u = f * c[:, 0] / c[:, 2] + (width - 1) / 2
    v = f * c[:, 1] / c[:, 2] + (height - 1) / 2
    return bool((u >= margin_px).all() and (u <= width - 1 - margin_px).all()
                and (v >= margin_px).all() and (v <= height - 1 - margin_px).all())


def draw_camera(rng: np.random.Generator, name: str, poses: str, width: int, height: int,
                envelope: ViewEnvelope = ENVELOPE) -> CameraSpec:
    """One camera drawn from ``envelope``: outside the reserved sectors for ``varied``, inside
    them for ``unseen``; redrawn until the whole sensor is in the image."""
    if poses not in ("varied", "unseen"):
        raise InvalidInputError(f"poses must be varied or unseen to draw, got {poses!r}")
    e = envelope
    for _ in range(MAX_DRAWS):
        if poses == "unseen":
            lo, hi = RESERVED_AZIMUTHS_DEG[int(rng.integers(len(RESERVED_AZIMUTHS_DEG)))]
            az = float(rng.uniform(lo, hi))
        else:
            az = float(rng.uniform(*e.azimuth_deg))
            if reserved_azimuth(az):
                continue
        el = math.radians(float(rng.uniform(*e.elevation_deg)))
        dist = float(rng.uniform(*e.distance_m))
        jx, jy = rng.uniform(-e.look_at_jitter_m, e.look_at_jitter_m, 2)
        target = (SENSOR_W / 2 + float(jx), SENSOR_H / 2 + float(jy), 0.0)
        a = math.radians(az)
        pos = (target[0] + dist * math.cos(el) * math.cos(a),
               target[1] + dist * math.cos(el) * math.sin(a), dist * math.sin(el))
        cam = CameraSpec(name, pos, target, float(rng.uniform(*e.fovy_deg)))
        if sensor_in_view(cam, width, height, e.margin_px):
            return cam
    raise InvalidInputError(f"no camera of the envelope sees the whole sensor at {width} x "
                            f"{height} px in {MAX_DRAWS} draws")


def draw_cameras(seed: int, n: int, poses: str, width: int, height: int) -> tuple[CameraSpec, ...]:
    """``n`` cameras of one sequence (``poses``: varied or unseen), seeded by ``seed``."""
    rng = np.random.default_rng([seed, 13])
    return tuple(draw_camera(rng, f"cam{i}", poses, width, height) for i in range(n))


def reserved_colour(rgb: tuple[float, float, float]) -> bool:
    """Whether ``rgb`` is a saturated colour of the reserved hues."""
    h, s, _ = colorsys.rgb_to_hsv(*rgb)
    lo, hi = RESERVED_HUES_DEG
    return s >= SATURATED and lo <= 360.0 * h <= hi


def reserved_look(texture: str, rgb: tuple[float, float, float]) -> bool:
    """Whether a table look is kept for evaluation."""
    return texture == RESERVED_TEXTURE or reserved_colour(rgb)


def _colour(rng: np.random.Generator, hue_deg: tuple[float, float], saturated: bool
            ) -> tuple[float, float, float]:
    s = float(rng.uniform(SATURATED, 0.9)) if saturated else float(rng.uniform(0.0, 0.15))
    h = float(rng.uniform(*hue_deg)) / 360.0
    r, g, b = colorsys.hsv_to_rgb(h, s, float(rng.uniform(*VALUE)))
    return (round(r, 4), round(g, 4), round(b, 4))


def draw_look(seed: int, surface: str) -> dict[str, Any]:
    """Scene keys of one sequence's table look (``surface``: varied or unseen), seeded."""
    if surface not in ("varied", "unseen"):
        raise InvalidInputError(f"surface must be varied or unseen to draw, got {surface!r}")
    rng = np.random.default_rng([seed, 11])
    if surface == "unseen":
        kind = int(rng.integers(3))
        texture = RESERVED_TEXTURE if kind != 1 else str(rng.choice(TRAIN_TEXTURES))
        if kind == 0:
            rgb = _colour(rng, (0.0, 360.0), bool(rng.integers(2)))
        else:
            rgb = _colour(rng, RESERVED_HUES_DEG, True)
    else:
        texture = str(rng.choice(TRAIN_TEXTURES))
        for _ in range(MAX_DRAWS):
            rgb = _colour(rng, (0.0, 360.0), bool(rng.integers(2)))
            if not reserved_colour(rgb):
                break
    return {"sensor_look": "table",
            "table": {"color": list(rgb), "texture": texture,
                      "gloss": round(float(rng.uniform(*GLOSS)), 3)}}
