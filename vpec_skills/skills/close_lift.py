"""CloseAndLift: close the gripper while pressing, lift, and ask whether the object came up.

The tail of a grasp, as a child skill any grasping skill can run once it has put its
fingertips around an object. It closes the gripper while its parent's force hold keeps the
press on the table (the commanded aperture advances at ``close_speed`` only while the press
stays below ``press + 2 * force_tolerance``, so the lift can take up the closing fingertips'
push), waits until the fingertips stop, lifts, and then weighs the evidence
(:mod:`vpec_skills.skills.held`). It succeeds once it has looked, whatever it saw: a parent
reads :attr:`CloseAndLift.held` (and :attr:`CloseAndLift.seen`, the sighting on the table) to
hold on or to try again. It fails only where no retry can help (a closed aperture at or below
``min_held_aperture``, a gripper without an aperture).

Fingertips pressed on a table and pulled together stick, load their flexures and jump, and the
closing tips' arc presses them harder into the table the further they close. Lift travel does
not see that press (the lift barely moves), so on the fused sense the regulator does not take
it up (measured in docs/notebook/grasp-2026-12-23b.md). With ``camera_floor`` the press
regulated while closing is the larger of the fused force and the camera's own: where the
camera sees the tips press harder than travel says, the lift rises to take it up.

With ``unstick_effort`` the gripper's mechanics and the pressure's picture say together when
the pressed tips stick: the closing effort has risen ``unstick_effort`` above its lowest since
the close began while the motor closed and the tips, as the pressure shows them, barely moved,
at an aperture still wider than ``pinch_aperture`` (not yet at the object). That is the tips'
flexures loading against the table's friction, not a grip. The closing then holds and the lift
rises ``unstick_step`` a frame until the effort falls back (then the raises the loop's dead
time kept from showing are taken back), so the tips slide on at a light press
(``unstick_press``, held both ways) instead of loading up and jumping over a thin object. Freed
tips slide with the motor, so its aperture is their rims' gap: once the effort rises at
``pinch_aperture`` or less they are on the object, and the lift holds where it is while the
gripper closes on, ``pinch_squeeze`` further (on to ``close_aperture`` where the grip is not
firm by then, its effort risen less than ``pinch_firm``), without waiting on the force (the
pinch's effort is not the table's press, and a hold that rose on it would lift the rims off a
thin object's edge). A pinch whose effort falls back halfway gave way: it was the table, not
the object, and the close goes on to ``close_aperture``.
"""

from __future__ import annotations

import dataclasses
import enum
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from vpec_skills.control import ForceRegulator
from vpec_skills.errors import InvalidInputError
from vpec_skills.interfaces import ObjectDetector
from vpec_skills.silhouette import project
from vpec_skills.skills.compose import ChildStep, handles
from vpec_skills.skills.context import Observation
from vpec_skills.skills.fingertips import FingertipKinematics, tracked_gap
from vpec_skills.skills.held import (
    EmptyClose,
    HeldEvidence,
    LiftWatch,
    collapsed,
    combine,
    where_it_lay,
)
from vpec_skills.skills.result import Outcome, Reason, fail, succeed
from vpec_skills.skills.safety import Safety
from vpec_skills.skills.skill import Skill
from vpec_skills.types import Detection, FloatArray

SETTLED_FRAMES = 6
"""Frames in a row over which the aperture must stay within :data:`SETTLED_SPAN`."""
SETTLED_SPAN = 2e-4
"""Largest aperture change (m) over :data:`SETTLED_FRAMES` frames of a settled close."""
STICK_FRAMES = 4
"""Frames over which the motor's closing and the pressure's gap are compared."""
STICK_CLOSE = 0.002
"""Closing (m) of the motor over :data:`STICK_FRAMES` frames that a sliding pair of tips
follows with at least half of it in their pressure's gap."""


@dataclass(frozen=True)
class CloseLiftParams:
    """Parameters of :class:`CloseAndLift`.

    Attributes:
        press: force held on the table while closing (N).
        force_tolerance: the closing waits while the press is ``2 * force_tolerance`` (N) or
            more above ``press``.
        lift_height: how far to lift after closing (m).
        close_aperture: aperture commanded to close (m; None = the joint's lower limit); the
            grasp's default squeezes the tendon gripper's tips 2 cm past touching.
        close_speed: rate (m/s) at which the commanded aperture closes, so the lift can take
            up the closing fingertips' push (None = command the final aperture at once).
            Fingertips that stand still while the closing waits on the force have not closed
            on anything: only frames that advanced it count toward the settled aperture.
        close_timeout: frame time allowed for the gripper to close (s).
        min_held_aperture: an aperture at or below this means nothing is between the fingertips
            (m); None skips the check (compliant fingertips close past an object's width, so
            calibrate it per gripper).
        verify_visually: after lifting, look for the object where it lay (still there = not
            held) and, with the fingertips' kinematics, watch its image as the lift rises.
        empty_close: what the gripper reads closed on nothing at ``close_aperture``
            (:func:`~vpec_skills.skills.held.measure_empty_close`); with it the grip has a
            say too. None = the camera alone decides.
        label: which detection is the object (None = the detector's best).
        drop_zone_px: how close (px) to the object's centroid a detection counts as "where it
            lay" (None = anywhere: an object the closing fingertips pushed aside is still on
            the table, not held).
        camera_floor: while closing, regulate the larger of the fused force and the camera's
            (see the module doc); False = the context's force alone.
        unstick_effort: rise of the gripper's closing effort (the driver's effort units) above
            its lowest since the close began that says the pressed tips stick (see the module
            doc); None = off.
        unstick_step: how far (m) the lift rises each frame the tips stick.
        unstick_max: the most (m) the lift rises to unstick them in one close.
        unstick_press: the press (N) held, lowering the lift as well as raising it, once the
            tips have come unstuck (freed tips rise as they close, and a hold that only
            rises would leave them over a thin object); None = ``press``, raising only.
        pinch_squeeze: how far (m) the motor closes past the aperture at which the tips
            reached the object, where the grip is firm by then (None = on to
            ``close_aperture``): squeezed harder, a thin object's edge is pressed into the
            table and springs out as the lift rises.
        pinch_firm: rise of the closing effort (the driver's units) that makes a pinch firm;
            one that reaches ``pinch_squeeze`` softer closes on to ``close_aperture``.
        pinch_aperture: the aperture (m) at or below which tips whose effort rises are on
            the object (its span where the tips meet it, and a margin); the unsticking acts
            only at wider apertures, and only with one.
    """

    press: float
    force_tolerance: float
    lift_height: float
    close_aperture: float | None = None
    close_speed: float | None = None
    close_timeout: float = 6.0
    min_held_aperture: float | None = None
    verify_visually: bool = True
    empty_close: EmptyClose | None = None
    label: str | None = None
    drop_zone_px: float | None = None
    camera_floor: bool = False
    unstick_effort: float | None = None
    unstick_step: float = 2e-4
    unstick_max: float = 0.004
    unstick_press: float | None = 0.3
    pinch_squeeze: float | None = 0.012
    pinch_firm: float = 0.04
    pinch_aperture: float | None = None

    def __post_init__(self) -> None:
        if not self.lift_height > 0:
            raise InvalidInputError(f"lift_height must be > 0, got {self.lift_height} m")
        if self.close_speed is not None and not self.close_speed > 0:
            raise InvalidInputError(f"close_speed must be positive, got {self.close_speed}")
        if self.unstick_effort is not None and not self.unstick_effort > 0:
            raise InvalidInputError(f"unstick_effort must be positive, got {self.unstick_effort}")
        if not self.unstick_step > 0:
            raise InvalidInputError(f"unstick_step must be positive, got {self.unstick_step} m")


def camera_floor(obs: Observation) -> Observation:
    """``obs`` with its force at least the camera's (where the camera sees contact): the press
    the fused sense misses while sticking fingertips load the table (see the module doc)."""
    seen = obs.visual
    if seen is None or not seen.contact or not seen.force > obs.state.force:
        return obs
    return dataclasses.replace(obs, state=dataclasses.replace(obs.state, force=seen.force))


class Grip(enum.StrEnum):
    """What :class:`StickWatch` says of the closing tips."""

    FREE = "free"
    STUCK = "stuck"
    PINCH = "pinch"


class StickWatch:
    """Tells sticking tips from sliding ones and from a pinch, frame by frame (see the module
    doc), from the gripper's closing effort, its aperture and the pressure's gap between the
    tips.

    Args:
        effort_rise: rise of the closing effort above its lowest that says the tips push on
            something (the table they stick to, or the object).
        pinch_aperture: the aperture (m) at or below which tips that push are on the object.
        max_raise: the most (m) the lift may rise to free the tips.
    """

    def __init__(self, effort_rise: float, pinch_aperture: float, max_raise: float) -> None:
        self.effort_rise = effort_rise
        self.pinch_aperture = pinch_aperture
        self.max_raise = max_raise
        self.state = Grip.FREE
        self.freed = False
        self.released = False
        self.raised = 0.0
        self.stuck_frames = 0
        self.rise = 0.0
        self._least = float("inf")
        self._window: deque[tuple[float, float]] = deque(maxlen=STICK_FRAMES)

    def update(self, closing_effort: float, aperture: float, gap: float | None) -> Grip:
        """This frame's verdict; ``released`` is True on the frame a stick ends with the
        effort falling back (the tips slipped). A pinch lasts until the effort falls back
        halfway: then what the tips pushed on gave way, and they were not on the object.
        Without ``gap`` (the camera does not show both tips) nothing new is said: the close is
        then the plain one."""
        self.released = False
        self._least = min(self._least, closing_effort)
        self.rise = closing_effort - self._least
        pushing = self.rise >= self.effort_rise
        if self.state is Grip.PINCH:
            if self.rise < self.effort_rise / 2:
                self.state = Grip.FREE
            return self.state
        if self.state is Grip.STUCK:
            self.released = self.rise < self.effort_rise / 2
            if self.released or self.raised >= self.max_raise:
                self.freed = self.freed or self.released
                self.state = Grip.FREE
                self._window.clear()
            return self.state
        if gap is None:
            self._window.clear()
            return self.state
        self._window.append((aperture, gap))
        if not pushing:
            return self.state
        if self._stalled() and self.raised < self.max_raise:
            self.state = Grip.STUCK
        elif aperture <= self.pinch_aperture:
            self.state = Grip.PINCH
        return self.state

    def _stalled(self) -> bool:
        """Whether over the last :data:`STICK_FRAMES` frames the motor closed
        :data:`STICK_CLOSE` or more while the pressure's gap shrank by less than half of it."""
        if len(self._window) < STICK_FRAMES:
            return False
        (ap0, gap0), (ap1, gap1) = self._window[0], self._window[-1]
        closed = ap0 - ap1
        return closed >= STICK_CLOSE and gap0 - gap1 < closed / 2


class CloseLiftPhase(enum.StrEnum):
    """What :class:`CloseAndLift` is doing."""

    CLOSE = "close"
    LIFT = "lift"


class CloseAndLift(Skill[CloseLiftParams]):
    """Close, lift, look (see the module doc). Inline: its parent's force hold moves the lift,
    and its parent stops the robot.

    Its clock starts on the frame it is started on (the parent's), so its phase times count
    from where the parent decided to close.

    Args:
        regulator: the parent's force hold, stepped every frame of the close.
        detector: what looks for the object on the table after the lift.
        centroid: where the object lay (px).
        params: as :class:`CloseLiftParams`.
        safety: the parent's.
        tips: where the fingertips are (anchored where they touched): with it, the lift also
            watches the object's image beside their silhouette (:class:`~vpec_skills.skills.
            held.LiftWatch`).
    """

    name = "close_lift"
    Params = CloseLiftParams
    Phase = CloseLiftPhase
    inline = True

    def __init__(self, regulator: ForceRegulator, detector: ObjectDetector,
                 centroid: FloatArray | None, params: CloseLiftParams, safety: Safety,
                 tips: FingertipKinematics | None = None) -> None:
        super().__init__(params, safety)
        self.tips = tips
        self.watch = LiftWatch(centroid) if centroid is not None and tips is not None else None
        self.regulator = regulator
        self.detector = detector
        self.centroid = centroid
        self.held = False
        self.seen: Detection | None = None
        self.evidence: HeldEvidence | None = None
        self.closed_aperture: float | None = None
        self.miss = ""
        self.sticks: StickWatch | None = None

    def _begin(self) -> None:
        assert self.ctx is not None
        obs = self.ctx.last
        p = self.params
        if obs is not None:
            self._t0 = self._t_last = obs.t
        self.enter(CloseLiftPhase.CLOSE)
        self._apertures: list[float] = []
        if p.unstick_effort is not None and p.pinch_aperture is not None:
            self.sticks = StickWatch(p.unstick_effort, p.pinch_aperture, p.unstick_max)
        self._lift_goal = 0.0
        lo = self.ctx.driver.joint_limits().get("gripper", (0.0, 0.1))[0]
        self._ap_goal = p.close_aperture if p.close_aperture is not None else lo
        self._full_goal = self._ap_goal
        now = obs.robot.positions.get("gripper") if obs is not None else None
        self._ap_cmd = now if p.close_speed else None
        if self._ap_cmd is None:
            self.command("gripper", self._ap_goal)

    def run_for(self, parent: Skill[Any], obs: Observation) -> ChildStep:
        """One frame for ``parent``, whose phase follows this one's while it runs."""
        step = parent.run_child(self, obs)
        if step.running and parent.phase != self.phase:
            parent.enter(self.phase)
        return step

    @handles(CloseLiftPhase.CLOSE)
    def _close(self, obs: Observation) -> Outcome | None:
        p = self.params
        fused = self.ctx is not None and self.ctx.fusion is not None
        if p.camera_floor:
            obs = camera_floor(obs)
        grip = self._watch_sticks(obs)
        slide = p.unstick_press if self.sticks is not None and self.sticks.freed else None
        if grip is not Grip.PINCH:
            self.regulator.step(obs, p.press if slide is None else slide,
                                rise_only=fused and slide is None)
        ap = obs.robot.positions.get("gripper")
        if ap is None:
            return fail(Reason.DRIVER_ERROR, "the driver reports no gripper aperture")
        stuck = grip is Grip.STUCK
        done = True
        if self._ap_cmd is not None and p.close_speed is not None:
            if self._ap_cmd > self._ap_goal:
                if stuck:
                    self._apertures.clear()
                elif grip is Grip.PINCH or obs.state.force < p.press + 2 * p.force_tolerance:
                    step = p.close_speed * self.frame_dt(obs)
                    self._ap_cmd = max(self._ap_goal, self._ap_cmd - step)
                    self.command("gripper", self._ap_cmd)
                else:
                    self._apertures.clear()
            done = self._ap_cmd <= self._ap_goal or ap > self._ap_cmd + 1e-3
        self._apertures.append(ap)
        recent = self._apertures[-SETTLED_FRAMES:]
        settled = (done and len(recent) == SETTLED_FRAMES
                   and max(recent) - min(recent) < SETTLED_SPAN)
        if settled or self.phase_time > p.close_timeout:
            self.closed_aperture = ap
            if collapsed(ap, p.min_held_aperture):
                return fail(Reason.NOT_GRASPED, f"the gripper closed to {ap * 1000:.1f} mm: "
                            "nothing between the fingertips")
            self._lift_goal = obs.robot.positions.get("lift", 0.0) + p.lift_height
            self.command("lift", self._lift_goal)
            self.enter(CloseLiftPhase.LIFT)
        return None

    def _watch_sticks(self, obs: Observation) -> Grip:
        """Step the :class:`StickWatch` (FREE without one) and act on it: raise the lift a
        step while the tips stick; when they slip, take back the raises sent within the
        loop's dead time (they had not reached this frame, and kept would lift the freed tips
        off the table); on the frame the pinch begins, bound the squeeze."""
        w, p = self.sticks, self.params
        effort = obs.robot.efforts.get("gripper")
        ap = obs.robot.positions.get("gripper")
        if w is None or effort is None or ap is None:
            return Grip.FREE
        before = w.state
        grip = w.update(-effort, ap, tracked_gap(obs))
        if grip is Grip.STUCK:
            self.regulator.raise_by(obs, p.unstick_step)
            w.raised += p.unstick_step
            w.stuck_frames += 1
        elif w.released:
            late = round(self.regulator.dead_time(obs) / self.frame_dt(obs))
            back = min(late * p.unstick_step, w.raised)
            if back > 0:
                self.regulator.raise_by(obs, -back)
                w.raised -= back
        if grip is Grip.PINCH and before is not Grip.PINCH and p.pinch_squeeze is not None:
            self._ap_goal = max(self._full_goal, ap - p.pinch_squeeze)
        else:
            soft = (grip is Grip.PINCH and self._ap_cmd is not None
                    and self._ap_cmd <= self._ap_goal and w.rise < p.pinch_firm)
            if soft or (before is Grip.PINCH and grip is not Grip.PINCH):
                self._ap_goal = self._full_goal
        return grip

    @handles(CloseLiftPhase.LIFT)
    def _lift(self, obs: Observation) -> Outcome | None:
        p = self.params
        self._watch_lift(obs)
        lift = obs.robot.positions.get("lift", 0.0)
        if abs(lift - self._lift_goal) >= 2e-3 and (obs.robot.moving or self.phase_time <= 0.5):
            return None
        if p.verify_visually:
            self.seen = where_it_lay(self.detector, obs.frame, self.centroid, p.label,
                                     p.drop_zone_px)
        ap = obs.robot.positions.get("gripper", 0.0)
        moved = self.watch.moved_with() if self.watch is not None else None
        self.evidence = combine(ap, obs.robot.efforts.get("gripper", 0.0), p.empty_close,
                                self.seen is not None, moved)
        self.held = not collapsed(ap, p.min_held_aperture) and self.evidence.held
        if self.held:
            return succeed("lifted, and the evidence says held")
        self.miss = ("after lifting, the object still lies where it was (or the gripper "
                     "closed on nothing)")
        if p.empty_close is not None:
            self.miss += f": {self.evidence.detail}"
        return succeed(self.miss)

    def _watch_lift(self, obs: Observation) -> None:
        """Show the lift watch this frame: the object's image beside the fingertips'
        silhouette, and their midpoint's image (where the frame is calibrated)."""
        if self.watch is None or self.tips is None or obs.frame.intrinsics is None:
            return
        pts = self.tips.points(obs)
        robot = self.tips.silhouette(obs)
        if pts is None or robot is None:
            return
        found = None
        for d in self.detector.detect_beside(obs.frame, robot):
            if self.params.label is None or d.label == self.params.label:
                found = np.asarray(d.centroid, dtype=np.float64)
                break
        self.watch.see(found, project(obs.frame, pts.mean(axis=0, keepdims=True))[0])
