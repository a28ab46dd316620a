"""Is the object held? The evidence a robot has after it closed and lifted, combined.

One picture cannot tell: an object left on the table whose image touches the lifted fingertips'
is dropped by a detector that ignores the gripper, and looks held. So the grasp asks its hands
as well as its eyes:

- **grip**: after the lift, the fingertips stopped short of where they close on nothing while
  they still push, or push against a load the empty gripper does not feel.
  :func:`measure_empty_close` reads that reference once, closing the gripper in the air (any
  robot can; no ground truth).
- **vision**: the detector still finds the object where it lay (on the table, not lifted);
  and, as the lift rises, whether the object's image moves with the fingertips' (held) or stays
  where it lay while theirs moves away (left on the table), told by :class:`LiftWatch` with the
  fingertips' silhouette set aside, so an object whose image touches the fingertips' counts.

:func:`combine` says held only when no evidence says otherwise; grip evidence is required when
the empty-close reference is known. :func:`where_it_lay` is the camera's question and
:func:`collapsed` the calibrated aperture's, which a grasp asks again every frame it holds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vpec_skills.errors import InvalidInputError
from vpec_skills.interfaces import Camera, ObjectDetector, RobotDriver
from vpec_skills.types import Detection, FloatArray, Frame

APERTURE_MARGIN = 0.0003
"""An aperture at least this far (m) above the empty close's means something is between the
fingertips. Tendon gripper, sim, closed to -20 mm (docs/notebook/grasp-2026-12-23.md): closed
on nothing in the air -18.15 to -18.46 mm over units 0-3, and after a missed grasp's lift
-18.29 mm (three trials) or -19.08 mm; holding an AA battery -16.78 mm, a 4 mm cable
-17.68 mm (0.61 mm above the empty close)."""
EFFORT_RATIO = 1.2
"""A gripper effort at least this many times the empty close's means the fingertips squeeze a
load (same runs: empty 0.141 in the air, 0.076-0.142 after a missed lift; holding the battery
0.267 = 1.9 x, the cable 0.192 = 1.36 x)."""
EFFORT_FLOOR = 0.02
"""Fingertips that stopped short of the empty close hold something only while they push on it
with at least this effort: a close that ended at a command the gripper reached pushes on
nothing (sim, 12 thin-object trials of docs/notebook/grasp-2026-12-24.md: held at 0.05-0.14,
left on the table stopped 18-28 mm short at 0.00). A gripper whose empty close reads less
reports no effort worth the name (the fake rig's reads none): its aperture alone speaks."""
SETTLE_FRAMES = 10
"""Frames a joint must stand still before the empty close is read."""
TIPS_MOVED_PX = 12.0
"""The fingertips' image must move this far (px) during the lift before the object's image has
a say: less, and an object left behind cannot be told from one carried."""
WITH_FRACTION = 0.5
"""The object's image moves with the fingertips' when it covers at least this fraction of
their image's move, along it."""
STAYED_PX = 4.0
"""The object's image stayed where it lay when it is within this (px) of where it lay."""


@dataclass(frozen=True)
class EmptyClose:
    """What the gripper reads closed on nothing (the grip evidence's reference).

    Attributes:
        aperture: the aperture it settles at (m).
        effort: the magnitude of its effort there (fraction of the limit).
        command: the aperture it was commanded to (m).
    """

    aperture: float
    effort: float
    command: float


def measure_empty_close(driver: RobotDriver, command: float, camera: Camera | None = None,
                        clearance: float = 0.03, timeout: float = 5.0) -> EmptyClose:
    """Close the gripper on nothing in the air and read where it stops and how hard it pulls;
    then put the lift and the gripper back where they were.

    Args:
        driver: the robot.
        command: the aperture the grasp closes to (m; clipped to the joint's limits, as a
            skill's command is).
        camera: where time moves with the frames (the sim, the fake rig), the camera to read
            while waiting; None = block on the driver's ``wait_until_idle``.
        clearance: how far (m) to raise the lift first, so the closing fingertips touch nothing.
        timeout: time (s) allowed for each motion.

    Raises:
        InvalidInputError: the driver reports no gripper or lift.
    """
    st = driver.state()
    if "gripper" not in st.positions or "lift" not in st.positions:
        raise InvalidInputError("measuring the empty close needs a gripper and a lift")
    lift, aperture = st.positions["lift"], st.positions["gripper"]
    lo, hi = driver.joint_limits().get("gripper", (command, command))
    command = min(max(command, lo), hi)
    for joint, value in (("lift", lift + clearance), ("gripper", command)):
        driver.move_to(joint, value)  # type: ignore[arg-type]
        _settle(driver, camera, joint, timeout)
    closed = driver.state()
    out = EmptyClose(float(closed.positions["gripper"]),
                     abs(float(closed.efforts.get("gripper", 0.0))), float(command))
    for joint, value in (("gripper", aperture), ("lift", lift)):
        driver.move_to(joint, value)  # type: ignore[arg-type]
        _settle(driver, camera, joint, timeout)
    return out


def _settle(driver: RobotDriver, camera: Camera | None, joint: str, timeout: float) -> None:
    """Wait until ``joint`` has stood still (within 10 um) for :data:`SETTLE_FRAMES` frames
    and the driver says it stopped: the compliant fingertips come to rest after the motor."""
    if camera is None:
        driver.wait_until_idle(timeout)
        return
    t0 = camera.read().timestamp
    last, still = driver.state().positions.get(joint), 0
    while camera.read().timestamp - t0 < timeout:
        st = driver.state()
        now = st.positions.get(joint)
        moved = now is None or last is None or abs(now - last) > 1e-5
        still = 0 if moved or st.moving else still + 1
        last = now
        if still >= SETTLE_FRAMES:
            return


@dataclass(frozen=True)
class HeldEvidence:
    """Each sense's say on whether the object is held (None = it has no say).

    Attributes:
        grip: the gripper's aperture and effort against the empty close.
        vision: False when the camera still sees the object where it lay.
        detail: the readings, in words, for the skill's message.
    """

    grip: bool | None
    vision: bool | None
    detail: str = ""

    @property
    def held(self) -> bool:
        """Held when no sense says otherwise."""
        return self.grip is not False and self.vision is not False


def grip_says_held(aperture: float, effort: float, empty: EmptyClose | None) -> bool | None:
    """Whether the fingertips stopped short of the empty close, pushing, or squeeze against a
    load (None without a reference)."""
    if empty is None:
        return None
    pushes = abs(effort) >= EFFORT_FLOOR or empty.effort < EFFORT_FLOOR
    short = aperture - empty.aperture >= APERTURE_MARGIN and pushes
    loaded = abs(effort) >= EFFORT_RATIO * max(empty.effort, 1e-3)
    return short or loaded


def combine(aperture: float, effort: float, empty: EmptyClose | None, seen_on_table: bool,
            moved_with: bool | None = None) -> HeldEvidence:
    """The grip's and the camera's evidence together (see the module doc); ``moved_with`` is
    :meth:`LiftWatch.moved_with`'s answer."""
    grip = grip_says_held(aperture, effort, empty)
    words = f"aperture {aperture * 1000:.2f} mm, effort {abs(effort):.2f}"
    if empty is not None:
        words += (f" (closed on nothing: {empty.aperture * 1000:.2f} mm, "
                  f"{empty.effort:.2f})")
    if seen_on_table:
        words += "; the camera sees the object where it lay"
    if moved_with is not None:
        words += ("; its image rose with the fingertips'" if moved_with
                  else "; its image stayed on the table as the fingertips' rose")
    vision = False if seen_on_table or moved_with is False else moved_with
    return HeldEvidence(grip, vision, words)


class LiftWatch:
    """The object's image against the fingertips' as the lift rises.

    Feed it every frame of the lift with the object's image centroid (px; None where the
    detector found nothing beside the fingertips' silhouette) and the fingertips' midpoint
    projected into the image (px). Only a sighting made once the fingertips' image has moved
    :data:`TIPS_MOVED_PX` counts: before that, carried and left behind look alike.

    Args:
        lay: where the object's image lay before the grasp (px).
    """

    def __init__(self, lay: FloatArray) -> None:
        self.lay = np.asarray(lay, dtype=np.float64)
        self.tips0: FloatArray | None = None
        self.obj0: FloatArray | None = None
        self.last: tuple[FloatArray, FloatArray] | None = None

    def see(self, obj: FloatArray | None, tips: FloatArray) -> None:
        """One frame: the object's image centroid (or None) and the fingertips' (px)."""
        tips = np.asarray(tips, dtype=np.float64)
        if self.tips0 is None:
            self.tips0 = tips
        if obj is None:
            return
        obj = np.asarray(obj, dtype=np.float64)
        if self.obj0 is None:
            self.obj0 = obj
        self.last = (obj, tips - self.tips0)

    def moved_with(self) -> bool | None:
        """True when the object's image moved with the fingertips', False when it stayed where
        it lay while theirs moved away, None when the camera cannot tell."""
        if self.last is None or self.obj0 is None:
            return None
        obj, move = self.last
        dist = float(np.linalg.norm(move))
        if dist < TIPS_MOVED_PX:
            return None
        if float(np.linalg.norm(obj - self.lay)) <= STAYED_PX:
            return False
        along = float((obj - self.obj0) @ (move / dist))
        return True if along >= WITH_FRACTION * dist else None


def collapsed(aperture: float, min_held_aperture: float | None) -> bool:
    """True when a calibrated ``min_held_aperture`` (m) says nothing is between the tips."""
    return min_held_aperture is not None and aperture <= min_held_aperture


def where_it_lay(detector: ObjectDetector, frame: Frame, centroid: FloatArray | None,
                 label: str | None, zone_px: float | None) -> Detection | None:
    """The detection of the object (``label``, or any) within ``zone_px`` (px; None =
    anywhere) of ``centroid``, where it lay before the grasp; None when the camera sees it
    nowhere there (or there is no centroid)."""
    if centroid is None:
        return None
    for d in detector.detect(frame):
        if label is not None and d.label != label:
            continue
        dist = float(np.hypot(*(np.asarray(d.centroid) - centroid)))
        if zone_px is None or dist <= zone_px:
            return d
    return None
