"""The ``color`` detector: HSV thresholds, morphological clean-up, connected components.

The paper found its objects by colour thresholding. This detector thresholds the frame in HSV
(OpenCV: H 0-179, S and V 0-255), opens and closes the mask, drops the gripper's own pixels
(large components of dark or flexure-grey pixels - suction cups, flexures, wrist - and anything
touching them, plus an optional caller-given exclusion mask; a large dark component clear of the
image border whose surface area fits the object's footprint is the object, e.g. an AA battery),
labels the connected components and returns the blobs whose size fits, best first, each with
its centroid, box and mask.

When the frame has a surface homography and the object's size is known (every preset knows it),
blobs are scored by how well their area *on the surface* matches the object's footprint, which
is what tells a 15 x 11 mm black microSD card from a black suction cup.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from vpec_skills.errors import InvalidInputError
from vpec_skills.interfaces import ObjectDetector
from vpec_skills.pressure import pixel_area_map
from vpec_skills.types import Detection, FloatArray, Frame, apply_homography

HSV = tuple[int, int, int]


@dataclass(frozen=True)
class Preset:
    """HSV ranges and footprint of one object kind.

    Attributes:
        ranges: (low, high) HSV triples; a low hue above the high hue wraps around 180.
        size_m: (length, width) of the footprint on the table (m).
        round: whether the footprint is round (area = pi/4 L W) or a rectangle.
        reliable: False where the colour barely differs from the table, shadows or gripper.
    """

    ranges: tuple[tuple[HSV, HSV], ...]
    size_m: tuple[float, float]
    round: bool = False
    reliable: bool = True

    @property
    def area_m2(self) -> float:
        """Footprint area (m^2)."""
        a = self.size_m[0] * self.size_m[1]
        return a * math.pi / 4 if self.round else a


DARK: tuple[HSV, HSV] = ((0, 0, 0), (179, 110, 70))
FLEXURE: tuple[HSV, HSV] = ((95, 12, 60), (130, 70, 225))
"""The simulated tendon gripper's blue-grey spring-steel flexures (the table is cream, hue ~30)."""
GRIPPER: tuple[tuple[HSV, HSV], ...] = (DARK, FLEXURE)

PRESETS: dict[str, Preset] = {
    "penny": Preset((((5, 120, 90), (19, 255, 255)),), (0.019, 0.019), round=True),
    "washer": Preset((((0, 0, 120), (179, 9, 210)),), (0.010, 0.010), round=True),
    "microsd_card": Preset((DARK,), (0.015, 0.011)),
    "small_green_pill": Preset((((45, 100, 50), (80, 255, 255)),), (0.010, 0.006), round=True),
    "large_pill": Preset((((18, 18, 90), (35, 70, 255)),), (0.021, 0.008), round=True),
    "bottle_cap": Preset(
        (((0, 150, 60), (8, 255, 255)), ((170, 150, 60), (179, 255, 255))), (0.03, 0.03), True
    ),
    "aa_battery": Preset((DARK,), (0.050, 0.014)),
    "binder_clip": Preset((((0, 0, 0), (179, 60, 130)),), (0.025, 0.024), reliable=False),
    "cable_segment": Preset((DARK,), (0.082, 0.004)),
    "screw": Preset((((0, 0, 60), (179, 15, 200)),), (0.032, 0.009), reliable=False),
    "tape_roll": Preset((((15, 24, 226), (40, 70, 255)),), (0.036, 0.036), True, reliable=False),
    "distractor_block": Preset((((100, 150, 60), (130, 255, 255)),), (0.03, 0.02)),
    "distractor_ball": Preset((((20, 150, 80), (32, 255, 255)),), (0.02, 0.02), round=True),
}
"""Presets for the simulated scene objects (vpec_sim.objects colours under the rig's lights).
``reliable=False`` ones share their colour with the table, shadows or the gripper."""


def _parse_ranges(ranges: Any) -> tuple[tuple[HSV, HSV], ...]:
    if isinstance(ranges, str):
        try:
            ranges = json.loads(ranges)
        except json.JSONDecodeError as exc:
            raise InvalidInputError(
                f"ranges must be JSON like [[[0,100,100],[10,255,255]]]: {exc}"
            ) from None
    try:
        out = tuple(
            (tuple(int(c) for c in lo), tuple(int(c) for c in hi)) for lo, hi in ranges
        )
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(
            f"ranges must be a list of (low, high) HSV triples: {exc}"
        ) from None
    for lo, hi in out:
        if len(lo) != 3 or len(hi) != 3:
            raise InvalidInputError(f"each HSV bound needs 3 values, got {lo}, {hi}")
        if not (0 <= lo[0] <= 179 and 0 <= hi[0] <= 179):
            raise InvalidInputError(f"hue must lie in 0..179 (OpenCV), got {lo[0]}, {hi[0]}")
        if any(not 0 <= c <= 255 for c in (*lo[1:], *hi[1:])):
            raise InvalidInputError("saturation and value must lie in 0..255")
    return out  # type: ignore[return-value]


def hsv_mask(image_rgb: npt.ArrayLike, ranges: Sequence[tuple[HSV, HSV]]) -> npt.NDArray[np.bool_]:
    """Pixels of an RGB image inside any of the HSV ranges (hue ranges may wrap)."""
    hsv = cv2.cvtColor(np.ascontiguousarray(image_rgb, dtype=np.uint8), cv2.COLOR_RGB2HSV)
    m = np.zeros(hsv.shape[:2], np.uint8)
    for lo, hi in ranges:
        if lo[0] <= hi[0]:
            m |= cv2.inRange(hsv, np.array(lo), np.array(hi))
        else:
            m |= cv2.inRange(hsv, np.array(lo), np.array((179, hi[1], hi[2])))
            m |= cv2.inRange(hsv, np.array((0, lo[1], lo[2])), np.array(hi))
    return m > 0


class ColorDetector(ObjectDetector):
    """Colour-threshold object detector (see the module doc).

    Args:
        preset: an object kind from :data:`PRESETS` ("penny", "washer", "microsd_card", ...).
        ranges: HSV ranges overriding the preset's (list of (low, high) triples, or JSON).
        label: label of the detections (default the preset's name, else "object").
        size_m: footprint (length, width) in metres, overriding the preset's.
        round: whether that footprint is round.
        min_area_px, max_area_px: blob size limits in pixels.
        area_tolerance: accept blobs whose surface area is within this factor of the footprint.
        open_px, close_px: kernel sizes of the morphological opening and closing.
        exclude_mask: boolean (H, W) mask of pixels never to report (e.g. the robot).
        exclude_gripper: drop large dark components (suction cups, wrist) and blobs touching them.
        gripper_min_area_px: gripper-coloured components at least this big count as the gripper.
        gripper_ranges: HSV ranges of the gripper's own colours (default dark + flexure grey).
        gripper_margin_px: how far around the gripper blobs are dropped.
        max_detections: at most this many detections, best first.
        roi_m: (x0, y0, x1, y1) surface rectangle (m) the centroid must lie in (needs the
            frame's homography); None = anywhere.
        border_px: ignore blobs within this many pixels of the image border.
    """

    def __init__(
        self,
        preset: str | None = None,
        ranges: Any = None,
        label: str | None = None,
        size_m: Sequence[float] | str | None = None,
        round: bool | str | None = None,
        min_area_px: int = 10,
        max_area_px: int = 8000,
        area_tolerance: float = 2.8,
        open_px: int = 3,
        close_px: int = 3,
        exclude_mask: npt.ArrayLike | None = None,
        exclude_gripper: bool | str = True,
        gripper_min_area_px: int = 350,
        gripper_margin_px: int = 2,
        gripper_ranges: Any = None,
        max_detections: int = 5,
        roi_m: Sequence[float] | str | None = None,
        border_px: int = 3,
    ) -> None:
        base: Preset | None = None
        if preset is not None:
            if preset not in PRESETS:
                raise InvalidInputError(
                    f"unknown colour preset {preset!r}; presets: {', '.join(sorted(PRESETS))}"
                )
            base = PRESETS[preset]
        if ranges is None and base is None:
            raise InvalidInputError("ColorDetector needs a preset or HSV ranges")
        self.ranges = _parse_ranges(ranges) if ranges is not None else base.ranges  # type: ignore[union-attr]
        self.label = label or preset or "object"
        if isinstance(size_m, str):
            size_m = [float(s) for s in size_m.replace("x", ",").split(",")]
        if size_m is not None and (len(size_m) != 2 or min(size_m) <= 0):
            raise InvalidInputError(f"size_m must be two positive lengths (m), got {size_m}")
        self.size_m = tuple(size_m) if size_m is not None else (base.size_m if base else None)
        rnd = _as_bool(round) if round is not None else (base.round if base else False)
        self.round = rnd
        self.min_area_px = int(min_area_px)
        self.max_area_px = int(max_area_px)
        if area_tolerance < 1:
            raise InvalidInputError(f"area_tolerance must be >= 1, got {area_tolerance}")
        self.area_tolerance = float(area_tolerance)
        self.open_px = int(open_px)
        self.close_px = int(close_px)
        self.exclude_mask = None if exclude_mask is None else np.asarray(exclude_mask, bool)
        self.exclude_gripper = _as_bool(exclude_gripper)
        self.gripper_min_area_px = int(gripper_min_area_px)
        self.gripper_margin_px = int(gripper_margin_px)
        self.gripper_ranges = GRIPPER if gripper_ranges is None else _parse_ranges(gripper_ranges)
        self.max_detections = int(max_detections)
        if isinstance(roi_m, str):
            roi_m = [float(s) for s in roi_m.split(",")]
        if roi_m is not None and len(roi_m) != 4:
            raise InvalidInputError(f"roi_m must be (x0, y0, x1, y1) in metres, got {roi_m}")
        self.roi_m = None if roi_m is None else tuple(float(r) for r in roi_m)
        self.border_px = int(border_px)
        self._area_cache: tuple[bytes, tuple[int, int], FloatArray] | None = None
        self.last_mask: npt.NDArray[np.bool_] | None = None
        self.preset = preset
        self.last_rejected: dict[str, int] = {}
        """Why the last frame's blobs of the object's colour were dropped: reason -> count."""

    @property
    def area_m2(self) -> float | None:
        """Expected footprint area (m^2), when the size is known."""
        if self.size_m is None:
            return None
        a = float(self.size_m[0] * self.size_m[1])
        return a * math.pi / 4 if self.round else a

    def _areas(self, frame: Frame) -> FloatArray | None:
        if frame.homography is None:
            return None
        key = (frame.homography.tobytes(), frame.size)
        if self._area_cache is None or self._area_cache[:2] != key:
            w, h = frame.size
            self._area_cache = (key[0], key[1], pixel_area_map(frame.homography, w, h))
        return self._area_cache[2]

    def gripper_mask(
        self, image_rgb: npt.ArrayLike, areas: FloatArray | None = None,
        robot: npt.NDArray[np.bool_] | None = None,
    ) -> npt.NDArray[np.bool_]:
        """Pixels taken to be the gripper: large components of dark or flexure-coloured pixels
        (suction cups joined to their flexures, the wrist), dilated by the margin.

        With per-pixel surface ``areas`` and a known footprint, a large component that lies
        clear of the image border (the robot enters the view from outside it) and whose surface
        area fits the object's footprint is the object, not the gripper (an AA battery).
        ``robot`` (the fingertips' silhouette from kinematics) is cut out first, so a dark
        object touching the fingertips is its own component.
        """
        grey = hsv_mask(image_rgb, self.gripper_ranges)
        if robot is not None:
            grey &= ~robot
        dark = grey.astype(np.uint8)
        n, lab, stats, _ = cv2.connectedComponentsWithStats(dark, connectivity=8)
        H, W = dark.shape
        want = self.area_m2
        big = np.zeros(dark.shape, bool)
        for i in range(1, n):
            if stats[i, cv2.CC_STAT_AREA] < self.gripper_min_area_px:
                continue
            comp = lab == i
            x, y, w, h = (int(stats[i, k]) for k in range(4))
            inside = x > 0 and y > 0 and x + w < W and y + h < H
            if inside and areas is not None and want is not None and want > 0:
                ratio = float(areas[comp].sum()) / want
                if 1 / self.area_tolerance <= ratio <= self.area_tolerance:
                    continue
            big |= comp
        if self.gripper_margin_px > 0 and big.any():
            k = 2 * self.gripper_margin_px + 1
            big = cv2.dilate(big.astype(np.uint8), np.ones((k, k), np.uint8)) > 0
        return big

    def mask(self, frame: Frame) -> npt.NDArray[np.bool_]:
        """The cleaned object mask of a frame (before choosing blobs)."""
        m: Any = hsv_mask(frame.image, self.ranges).astype(np.uint8)
        if self.open_px > 1:
            m = cv2.morphologyEx(m, cv2.MORPH_OPEN, np.ones((self.open_px, self.open_px), np.uint8))
        if self.close_px > 1:
            m = cv2.morphologyEx(
                m, cv2.MORPH_CLOSE, np.ones((self.close_px, self.close_px), np.uint8)
            )
        out: npt.NDArray[np.bool_] = np.asarray(m > 0, dtype=bool)
        if self.exclude_mask is not None:
            if self.exclude_mask.shape != out.shape:
                raise InvalidInputError(
                    f"exclude_mask shape {self.exclude_mask.shape} differs from the frame's "
                    f"{out.shape}"
                )
            out &= ~self.exclude_mask
        return out

    def detect(self, frame: Frame) -> list[Detection]:
        """Blobs of the object's colour, best first (an empty list when there are none)."""
        return self._detect(frame, None)

    def detect_beside(self, frame: Frame, robot: npt.ArrayLike) -> list[Detection]:
        """:meth:`detect` with the robot's silhouette (from its kinematics) cut out of the
        object's and the gripper's pixels: a blob that touched only the fingertips is kept."""
        r = np.asarray(robot, dtype=bool)
        if r.shape != frame.image.shape[:2]:
            raise InvalidInputError(f"robot mask shape {r.shape} differs from the frame's "
                                    f"{frame.image.shape[:2]}")
        return self._detect(frame, r)

    def _detect(self, frame: Frame, robot: npt.NDArray[np.bool_] | None) -> list[Detection]:
        m = self.mask(frame)
        if robot is not None:
            m &= ~robot
        self.last_mask = m
        rejected: dict[str, int] = {}
        self.last_rejected = rejected
        n, lab, stats, cents = cv2.connectedComponentsWithStats(m.astype(np.uint8), connectivity=8)
        if n <= 1:
            return []
        areas = self._areas(frame)
        grip = self.gripper_mask(frame.image, areas, robot) if self.exclude_gripper else None
        want = self.area_m2
        cands: list[tuple[float, Detection]] = []

        def reject(why: str) -> None:
            rejected[why] = rejected.get(why, 0) + 1

        for i in range(1, n):
            a_px = int(stats[i, cv2.CC_STAT_AREA])
            if not self.min_area_px <= a_px <= self.max_area_px:
                reject(f"outside {self.min_area_px}-{self.max_area_px} px")
                continue
            blob = lab == i
            if grip is not None and (blob & grip).any():
                reject("touching the gripper")
                continue
            score = min(1.0, a_px / 200.0)
            if areas is not None and want is not None:
                a_m2 = float(areas[blob].sum())
                ratio = a_m2 / want if want > 0 else math.inf
                if not 1 / self.area_tolerance <= ratio <= self.area_tolerance:
                    reject("too small for the footprint" if ratio < 1 else
                           "too large for the footprint")
                    continue
                score = math.exp(-abs(math.log(ratio)))
            x, y, w, h = (int(stats[i, k]) for k in (0, 1, 2, 3))
            b = self.border_px
            H_img, W_img = m.shape
            if b > 0 and (x < b or y < b or x + w > W_img - b or y + h > H_img - b):
                reject("at the image border")
                continue
            if self.roi_m is not None and frame.homography is not None:
                sx, sy = apply_homography(np.linalg.inv(frame.homography), cents[i])[0]
                x0, y0, x1, y1 = self.roi_m
                if not (min(x0, x1) <= sx <= max(x0, x1) and min(y0, y1) <= sy <= max(y0, y1)):
                    reject("outside roi_m")
                    continue
            det = Detection(
                label=self.label,
                centroid=(float(cents[i][0]), float(cents[i][1])),
                score=float(score),
                mask=blob,
                box=(float(x), float(y), float(x + w - 1), float(y + h - 1)),
            )
            cands.append((score, det))
        cands.sort(key=lambda c: -c[0])
        return [d for _, d in cands[: self.max_detections]]

    def describe(self) -> str:
        """The colour, footprint and region looked in, and what the last frame's blobs of that
        colour were dropped for (the options to change are named as ``--detector-opt`` takes
        them)."""
        what = f"preset {self.preset!r}: " if self.preset else ""
        ranges = ", ".join(f"{list(lo)}-{list(hi)}" for lo, hi in self.ranges)
        out = f"colour {what}HSV ranges {ranges}"
        if self.size_m is not None:
            out += (f", size_m {self.size_m[0] * 1000:.0f} x {self.size_m[1] * 1000:.0f} mm "
                    f"(area_tolerance x{self.area_tolerance:g})")
        out += (" within roi_m " + ", ".join(f"{v:g}" for v in self.roi_m) + " m"
                if self.roi_m is not None else " anywhere in the image")
        out += f", {self.border_px} px clear of its border"
        if self.exclude_gripper:
            out += ", not touching the gripper"
        if self.last_rejected:
            why = ", ".join(f"{k} {v}" for k, v in sorted(self.last_rejected.items()))
            out += f"; last frame's blobs of that colour dropped: {why}"
        elif self.last_mask is not None:
            out += "; the last frame had no pixels of that colour"
        return out

    @property
    def ranges_are_dark(self) -> bool:
        """Whether the object's colour is the gripper's (dark), so big dark blobs are gripper."""
        return any(hi[2] <= DARK[1][2] + 10 for _, hi in self.ranges)


def _as_bool(v: bool | str) -> bool:
    if isinstance(v, str):
        return v.strip().lower() in ("1", "true", "yes", "on")
    return bool(v)
