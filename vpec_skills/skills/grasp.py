"""GraspSmallObject: the paper's grasp of small, flat objects while pressing on the table.

Find the object's centroid with the detector; make contact; servo the mean of the two fingertip
pressure peaks to the centroid while holding force; within ``radius`` close the gripper, still
holding force; lift; verify the object stays held for ``hold_time``. A close that leaves the
object on the table finds it again, reopens the gripper and closes once more (``attempts``).

An elongated object lying along the closing axis cannot be straddled, and pressed fingertips
servoed along it push it (a battery rolls away). So on the first frame of a press that shows
both fingertips (the closing axis), the grasp lifts them clear, turns the wrist across the
object's long axis and carries their midpoint over the object's centroid in the air, then
touches down astride it, servos the rest and closes (:mod:`vpec_skills.skills.align`).

The first touch can land a fingertip on a tall object (the tape roll, a battery): that one
presses the object, not the table, and the other hangs in the air, so the force says contact
while the table's pressure shows neither, and the probe, which needs both, would wait out its
budget. With ``blind_after`` set (off by default), a probe that sees no fingertip for that
many seconds of contact lifts the fingertips clear, makes the fused force forget the height it
remembered from the touch (the object's top), carries them :data:`BLIND_STEP` along the
surface's x (the base), then, blind again, as far the other way, and touches down there. The
next press that shows both fingertips carries their midpoint back over the object in the air
(a servo on the table from there would drag a fingertip into it). Where the fingertips are is
not known then (the pressure is what says it), so the direction is fixed; by the geometry, a
6 cm step takes both off a 36 mm roll unless it heads within about 20 degrees of the way from
the other fingertip to the resting one, and the step back covers that.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vpec_skills.control import ForceParams
from vpec_skills.errors import InvalidInputError
from vpec_skills.interfaces import ObjectDetector
from vpec_skills.skills.align import YawAlign
from vpec_skills.skills.close_lift import CloseAndLift, CloseLiftParams
from vpec_skills.skills.compose import ContactWatch, handles
from vpec_skills.skills.context import Observation
from vpec_skills.skills.fingertips import FingertipKinematics, pressed_tips
from vpec_skills.skills.held import EmptyClose, HeldEvidence, collapsed, where_it_lay
from vpec_skills.skills.points import kinematic_jacobian
from vpec_skills.skills.result import Metric, Outcome, Reason, fail, succeed
from vpec_skills.skills.safety import Safety
from vpec_skills.skills.servo import ServoParams, ServoSkill
from vpec_skills.skills.sightings import Sightings
from vpec_skills.types import Detection, FloatArray

ALIGN_RISEN = 0.003
"""How close (m) to its raised position the lift must be before the wrist turns."""
ALIGN_HOP_MAX = 0.05
"""The farthest (m) the midpoint is carried in the air (a wrong sighting must not fling it);
after a blind press's step aside, that and twice :data:`BLIND_STEP`, the way back."""
ALIGN_YAW_SETTLED = 0.03
"""How close (rad) to its goal the wrist must be before the fingertips touch down again."""
BLIND_STEP = 0.06
"""How far (m) a blind press carries the fingertips along the base before touching down again
(its second, twice as far back): farther than a fingertip resting on the object and the one
beside it can both stay on it."""
BLIND_SETTLED = 0.001
"""How close (m) to their goals the base and the arm must be before touching down again, where
the wrist does not turn."""
STIFFNESS_MARGIN = 4.0
"""Grasping slides and closes the fingertips while it presses, and the estimate then swings
several times more than the force, so the lift's steps are sized for 4 x the first contact's
stiffness (the trials it was chosen on: docs/notebook/grasp-defaults-2026-12-23.md)."""


@dataclass(frozen=True)
class GraspParams(ServoParams):
    """Parameters of :class:`GraspSmallObject`, beside those of :class:`ServoParams` (its
    ``force`` is held on the table while servoing and closing; its ``force_params`` size the
    lift's steps for :data:`STIFFNESS_MARGIN` times the stiffness the first press measured).

    Attributes:
        close_force: force held while closing, where it differs (N; None = ``force``): a
            press the camera needs to see the fingertips while servoing loads the closing
            fingertips' flexures on the table, so they stick and hop.
        radius: close once the fingertip mean is this close to the centroid (px).
        lift_height: how far to lift after closing (m).
        hold_time: the object must stay held this long after lifting (s).
        label: which detection to take (None = the detector's best).
        open_aperture: open the gripper to this (m) before contact (None = leave it).
        close_aperture, close_speed, close_timeout, min_held_aperture, verify_visually,
            empty_close, drop_zone_px, close_camera_floor: the close, the lift and the held check
            after it, as :class:`~vpec_skills.skills.close_lift.CloseLiftParams` (without the
            ``close_`` of the last; ``close_force`` or ``force`` is its ``press``); the hold
            asks the calibrated aperture and the camera again every frame (seen where it lay =
            dropped).
        unstick_effort, unstick_step, unstick_press, pinch_squeeze, pinch_firm: the close's
            unsticking (``unstick_effort`` None = off), as
            :class:`~vpec_skills.skills.close_lift.CloseLiftParams`; its ``pinch_aperture`` is
            the gap at which round tips of ``tip_width`` meet the detection's mask, closing
            along the line through them, plus ``pinch_margin``.
        tip_width: a fingertip's diameter (m; the tendon gripper's cups).
        pinch_margin: how far (m) short of the object the tips count as on it (the motor
            lags the tips it drives).
        hold_slip: the hold fails ``DROPPED`` the frame the aperture has moved this far (m)
            from where it was when the hold began (None = no such check). A held object keeps
            the squeezed fingertips apart; once it slips out they spring to a new aperture at
            once, while a firm hold barely drifts (docs/notebook/grasp-defaults-2026-12-23.md).
        within_frames: frames in a row within ``radius`` before closing.
        detect_frames: frames to look for the object before NO_OBJECT.
        redetect: refresh the centroid while the gripper is still far from it.
        touch_to_look: when ``detect_frames`` frames find nothing (once per close attempt),
            touch the table first (the pressure then shows where the fingertips are: their
            silhouette, :mod:`vpec_skills.skills.fingertips`) and look again beside it, before
            ``NO_OBJECT``: a long object whose image touches the open fingertips' is found.
        attempts: closes tried before ``NOT_GRASPED``. A close that leaves the object on the
            table (the lift shows it still there) finds it again while the gripper is still up
            and closed (where the open fingertips cannot hide it), opens the gripper, presses
            and servos to it (the Jacobian already known) and closes again (why a second
            close: docs/skills.md, "GraspSmallObject").
        reopen_timeout: frame time allowed to reopen the gripper before a retry (s).
        align_elongation: turn the wrist across an object whose detection mask, on the
            surface, spreads this many times more along its long axis than across it (see the
            module doc); None = never turn.
        align_tolerance: a closing axis within this (rad) of across the object is not turned.
        align_clearance: how high (m) the fingertips rise above where they pressed to turn
            (clear of the tallest object they may sweep over).
        align_turns: the most turns in one grasp; a second corrects the first (its error, or
            a wrist that turns the other way in the surface frame).
        align_timeout: frame time (s) allowed for the lift to rise (``TIMEOUT`` where it has
            not; risen, the wrist turns even if the force still reads contact) and again for
            the turn, before touching down wherever the wrist got to.
        blind_after: how long (s) the probe may press with no fingertip in the pressure before
            the fingertips step aside and touch down again (see the module doc); None (the
            default) = wait for the probe's budget. 4 s was judged on fresh seeds and, by the
            rule written before, ships off (docs/notebook/grasp-2026-12-24c.md).
        align_hop: while the fingertips are in the air, carry their midpoint over the object
            with the base and the arm, by the rigid robot's kinematic Jacobian (base along the
            surface's x, arm along its y, as ``jacobian="kinematic"``): in the air the gripper
            is rigid, while a probed Jacobian holds for tips that stick and slide. False
            turns them where they are.
        timeout: frame-time budget (s) for everything before the hold; the default safety's
            budget adds ``hold_time``, so a planner's long hold does not end ``TIMEOUT``.
    """

    force: float = 3.0
    close_force: float | None = None
    radius: float = 4.0
    lift_height: float = 0.05
    hold_time: float = 5.0
    label: str | None = None
    open_aperture: float | None = None
    close_aperture: float | None = -0.02
    min_held_aperture: float | None = None
    verify_visually: bool = True
    empty_close: EmptyClose | None = None
    hold_slip: float | None = 0.001
    drop_zone_px: float | None = None
    gain: float = 1.5
    max_speed: float = 0.02
    within_frames: int = 3
    detect_frames: int = 10
    contact_lost_time: float = 0.6
    close_timeout: float = 6.0
    close_speed: float | None = 0.03
    close_camera_floor: bool = False
    unstick_effort: float | None = None
    unstick_step: float = 2e-4
    unstick_press: float | None = 0.3
    pinch_squeeze: float | None = 0.012
    pinch_firm: float = 0.04
    tip_width: float = 0.019
    pinch_margin: float = 0.004
    redetect: bool = True
    touch_to_look: bool = True
    attempts: int = 2
    reopen_timeout: float = 3.0
    align_elongation: float | None = 1.6
    align_tolerance: float = 0.26
    align_clearance: float = 0.02
    align_turns: int = 2
    align_timeout: float = 6.0
    align_hop: bool = True
    blind_after: float | None = None
    force_params: ForceParams = field(
        default_factory=lambda: ForceParams(stiffness_margin=STIFFNESS_MARGIN)
    )
    timeout: float = 90.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.radius <= 0 or self.lift_height <= 0 or self.hold_time < 0:
            raise InvalidInputError("radius and lift_height must be > 0, hold_time >= 0")
        CloseLiftParams(self.force, self.force_tolerance, self.lift_height, self.close_aperture,
                        self.close_speed, unstick_effort=self.unstick_effort,
                        unstick_step=self.unstick_step)
        if self.tip_width < 0 or self.pinch_margin < 0:
            raise InvalidInputError("tip_width and pinch_margin must be >= 0 m")
        if self.attempts < 1:
            raise InvalidInputError(f"attempts must be at least 1, got {self.attempts}")
        if self.hold_slip is not None and not self.hold_slip > 0:
            raise InvalidInputError(f"hold_slip must be positive, got {self.hold_slip}")
        if self.align_elongation is not None and not self.align_elongation > 1:
            raise InvalidInputError(
                f"align_elongation must be > 1 (or None), got {self.align_elongation}")
        if self.blind_after is not None and not self.blind_after > 0:
            raise InvalidInputError(f"blind_after must be > 0 s (or None), got {self.blind_after}")
        if not (0 < self.align_tolerance < np.pi / 2 and self.align_clearance > 0
                and self.align_turns >= 1 and self.align_timeout > 0):
            raise InvalidInputError(
                "align_tolerance must lie in (0, pi/2) rad, align_clearance and align_timeout "
                "> 0, align_turns >= 1")


class GraspPhase(enum.StrEnum):
    """The phases of :class:`GraspSmallObject`, in order."""

    DETECT = "detect"
    CONTACT = "contact"
    PROBE = "probe"
    STEP_ASIDE = "step_aside"
    ALIGN = "align"
    SERVO = "servo"
    CLOSE = "close"
    LIFT = "lift"
    REOPEN = "reopen"
    HOLD = "hold"


class GraspSmallObject(ServoSkill[GraspParams]):
    """Grasp a small flat object the paper's way (see the module doc).

    Example::

        det = load_detector("color", preset="penny")
        r = GraspSmallObject(det, force=2.0, radius=4.0, lift_height=0.05).run(ctx)
    """

    name = "grasp"
    Params = GraspParams
    Phase = GraspPhase

    def __init__(
        self,
        detector: ObjectDetector | None = None,
        params: GraspParams | None = None,
        safety: Safety | None = None,
        **kw: Any,
    ) -> None:
        super().__init__(params, safety, **kw)
        self.detector = detector

    def default_safety(self) -> Safety:
        """The ceiling at ``max_force``; the budget ``timeout`` plus the ``hold_time``."""
        return Safety(max_force=self.params.max_force,
                      timeout=self.params.timeout + self.params.hold_time)

    def _begin(self) -> None:
        assert self.ctx is not None
        p = self.params
        self._det = self.detector or self.ctx.detector
        if self._det is None:
            raise InvalidInputError("GraspSmallObject needs a detector (argument or context)")
        self.enter(GraspPhase.DETECT)
        self._sight = Sightings(self._det, p.label)
        self.centroid: FloatArray | None = None
        self.detection: Detection | None = None
        self.begin_servo()
        self._q_ref: FloatArray | None = None
        self._within = 0
        self._watch = ContactWatch(p.contact_lost_time)
        self._closing: CloseAndLift | None = None
        self._servo_error: float | None = None
        self._closed_aperture: float | None = None
        self._evidence: HeldEvidence | None = None
        self._tips = FingertipKinematics()
        self._touched_to_look = self._looking = False
        self._hold_aperture: float | None = None
        self._last_obs: Observation | None = None
        self._attempt = 1
        self._opening = False
        self._opened_at = 0.0
        self._open_to: float | None = p.open_aperture
        self._align = (None if p.align_elongation is None else
                       YawAlign(p.align_elongation, p.align_tolerance, p.align_turns))
        self._align_due = False
        self._align_plan: tuple[float, float | None, FloatArray | None] | None = None
        self._hop_due = False
        self._align_turning = False
        self._blind_since: float | None = None
        self._blind_steps = 0
        if p.open_aperture is not None:
            self.command("gripper", p.open_aperture)

    def _step(self, obs: Observation) -> Outcome | None:
        p = self.params
        self._last_obs = obs
        if self._open_to is None:
            self._open_to = obs.robot.positions.get("gripper")
        if self.ctx is not None and self.centroid is not None:
            self.ctx.annotate(target_u=float(self.centroid[0]),
                              target_v=float(self.centroid[1]), target_force=p.force)
        return self.step_phase(obs)

    @handles(GraspPhase.DETECT)
    def _detect(self, obs: Observation) -> Outcome | None:
        p = self.params
        self._sight.look(obs.frame, self._tips.silhouette(obs))
        if self._located():
            self._start_contact()
            return None
        if self._sight.tries >= p.detect_frames:
            if p.touch_to_look and not self._touched_to_look:
                self._touched_to_look = self._looking = True
                self._start_contact()
                return None
            return fail(Reason.NO_OBJECT, self._sight.why_not())
        return None

    def _located(self) -> bool:
        """Take the median of three sightings as the target, once there are three."""
        c = self._sight.centroid()
        if c is not None:
            self.centroid, self.detection = c, self._sight.found[-1]
        return c is not None

    def _start_contact(self) -> None:
        self.enter(GraspPhase.CONTACT)
        self.start_acquire("fingertips", press_only=self._looking)

    @handles(GraspPhase.CONTACT, GraspPhase.PROBE)
    def _contact(self, obs: Observation) -> Outcome | None:
        """Press, then take the Jacobian (an AcquireContact child); a touch made to look
        again (``touch_to_look``) anchors the fingertips and goes back to detecting; a blind
        probe steps aside (see the module doc)."""
        if self._blind(obs) and self._start_step_aside(obs):
            return None
        step = self.acquired(obs, self.params.radius / 4)
        if step.succeeded and self._looking:
            self._looking = False
            self._tips.anchor(obs)
            self._sight.restart()
            self.enter(GraspPhase.DETECT)
            return None
        if step.succeeded:
            self._align_due = True
            self.enter(GraspPhase.SERVO)
        return step.outcome

    @handles(GraspPhase.SERVO)
    def _servo(self, obs: Observation) -> Outcome | None:
        p = self.params
        assert self.centroid is not None and self.servo is not None
        self.regulator.step(obs, p.force)
        if self._watch.lost(obs.t, obs.state.contact):
            return fail(Reason.CONTACT_LOST, f"contact with the table lost in phase {self.phase}")
        if obs.robot.moving and self._q_ref is None:
            return None
        M = obs.state.fingertip_mean
        q = self.joints(obs)
        if self._q_ref is None:
            self._q_ref = q.copy()
        if M is None:
            return None
        Ma = np.asarray(M, dtype=np.float64)
        if self._align_due and self._start_align(obs, q, Ma):
            return None
        err = float(np.hypot(*(self.centroid - Ma)))
        self._servo_error = err
        if p.redetect and err > 4 * p.radius:
            d = self._sight.pick(obs.frame)
            if d is not None and np.hypot(*(np.asarray(d.centroid) - self.centroid)) < 3 * err:
                self.centroid = 0.8 * self.centroid + 0.2 * np.asarray(d.centroid)
        if err <= p.radius:
            self._within += 1
            if self._within >= p.within_frames:
                self._q_ref = q.copy()
                self._tips.anchor(obs)
                self.enter(GraspPhase.CLOSE)
                self._start_close(obs)
                return None
        else:
            self._within = 0
        self._q_ref = self.servo.step(q, Ma, self.centroid, self._q_ref, self.frame_dt(obs))
        self.command_joints(self._q_ref)
        return None

    def _start_align(self, obs: Observation, q: FloatArray, mean: FloatArray) -> bool:
        """Decide, on the first frame of a press that shows both fingertips, whether to turn the
        wrist across the object (a press that never shows both closes as it is), or, after a
        blind press's step aside, only to carry their midpoint over it (a servo on the table
        from there would drag a fingertip into the object); where it does, lift the fingertips
        clear and enter :attr:`GraspPhase.ALIGN`."""
        p = self.params
        tips = pressed_tips(obs)
        yaw = obs.robot.positions.get("wrist_yaw")
        lift = obs.robot.positions.get("lift")
        if tips is None:
            return False
        self._align_due = False
        hop_only, self._hop_due = self._hop_due, False
        if lift is None or (not hop_only and (self._align is None or yaw is None)):
            return False
        mask = self.detection.mask if self.detection is not None else None
        turn = (self._align.turn(tips, mask, obs.homography)
                if self._align is not None and yaw is not None else None)
        if turn is None and not hop_only:
            return False
        yaw_to = None
        if turn is not None and yaw is not None:
            yaw_to = yaw + turn
            limits = self.ctx.driver.joint_limits().get("wrist_yaw") if self.ctx else None
            if limits is not None and not limits[0] <= yaw_to <= limits[1]:
                yaw_to -= float(np.copysign(np.pi, turn))
        q_to = None
        H = obs.homography
        if (p.align_hop or hop_only) and H is not None and self.centroid is not None and \
                tuple(p.probe.joints) == ("base", "arm"):
            J = kinematic_jacobian(H, tips.mean(axis=0))
            dq = np.linalg.solve(J, self.centroid - mean)
            n = float(np.linalg.norm(dq))
            most = ALIGN_HOP_MAX + (2 * BLIND_STEP if hop_only else 0.0)
            q_to = q + (dq if n <= most else dq * (most / n))
        if yaw_to is None and q_to is None:
            return False
        self._align_plan = (lift + p.align_clearance, yaw_to, q_to)
        self._align_turning = False
        self.command("lift", lift + p.align_clearance)
        self.enter(GraspPhase.ALIGN)
        return True

    @handles(GraspPhase.ALIGN, GraspPhase.STEP_ASIDE)
    def _in_the_air(self, obs: Observation) -> Outcome | None:
        """Rise clear, turn the wrist and carry the midpoint where the plan says (over the
        object; aside, off a blind press), then touch down again (the known Jacobian kept: the
        midpoint lies on the wrist's axis, so it moves with the base and the arm as before)."""
        p = self.params
        assert self._align_plan is not None
        lift_to, yaw_to, q_to = self._align_plan
        if not self._align_turning:
            risen = obs.robot.positions.get("lift", lift_to) >= lift_to - ALIGN_RISEN
            late = self.phase_time > p.align_timeout
            if risen and (late or not obs.state.contact):
                if self.phase == GraspPhase.STEP_ASIDE and self.ctx is not None and \
                        self.ctx.fusion is not None:
                    self.ctx.fusion.forget_surface()
                if yaw_to is not None:
                    self.command("wrist_yaw", yaw_to)
                if q_to is not None:
                    self.command_joints(q_to)
                self._align_turning = True
            elif late:
                why = ("step off the object" if self.phase == GraspPhase.STEP_ASIDE
                       else "turn the wrist")
                return fail(Reason.TIMEOUT, f"the lift did not rise {p.align_clearance * 1000:.0f} "
                            f"mm within {p.align_timeout} s to {why}")
            return None
        if yaw_to is not None:
            yaw = obs.robot.positions.get("wrist_yaw", yaw_to)
            settled = abs(yaw - yaw_to) < ALIGN_YAW_SETTLED
        else:
            settled = q_to is None or float(np.max(np.abs(self.joints(obs) - q_to))) < BLIND_SETTLED
        if ((settled and not obs.robot.moving)
                or self.phase_time > 2 * p.align_timeout):
            self._touch_down()
        return None

    def _touch_down(self) -> None:
        """Press again after a move in the air (a Jacobian already taken is kept)."""
        self._within = 0
        self._q_ref = None
        if self.servo is not None:
            self.servo.reset()
        self._watch = ContactWatch(self.params.contact_lost_time)
        self._start_contact()

    def _blind(self, obs: Observation) -> bool:
        """Whether the probe has pressed for ``blind_after`` s with no fingertip in sight."""
        p = self.params
        s = obs.state
        seen = [t for t in (s.left, s.right) if t is not None and not t.missed]
        if (p.blind_after is None or self.phase != GraspPhase.PROBE or not s.contact or seen
                or self._blind_steps >= 2):
            self._blind_since = None
            return False
        if self._blind_since is None:
            self._blind_since = obs.t
        return obs.t - self._blind_since >= p.blind_after

    def _start_step_aside(self, obs: Observation) -> bool:
        """Stop the probe, lift the fingertips clear and enter :attr:`GraspPhase.STEP_ASIDE`
        (False where the probe does not move the base and the arm, or the lift is unknown)."""
        p = self.params
        lift = obs.robot.positions.get("lift")
        if lift is None or tuple(p.probe.joints) != ("base", "arm") or self.acquire is None:
            return False
        step = BLIND_STEP if self._blind_steps == 0 else -2 * BLIND_STEP
        self._blind_steps += 1
        self._hop_due = True
        self._blind_since = None
        self.acquire.cancel()
        self.acquire = None
        self._align_plan = (lift + p.align_clearance, None,
                            self.joints(obs) + np.array([step, 0.0]))
        self._align_turning = False
        self.command("lift", lift + p.align_clearance)
        self.enter(GraspPhase.STEP_ASIDE)
        return True

    def _start_close(self, obs: Observation) -> None:
        """Start the close, the lift and the held check (a :class:`CloseAndLift` child)."""
        p = self.params
        assert self._det is not None
        pinch = None
        H = obs.homography
        mask = self.detection.mask if self.detection is not None else None
        if p.unstick_effort is not None and mask is not None and H is not None:
            span = self._tips.span(mask, H, p.tip_width / 2)
            pinch = None if span is None else span + p.pinch_margin
        self._closing = self.start_child(CloseAndLift(self.regulator, self._det, self.centroid,
            CloseLiftParams(
                press=p.force if p.close_force is None else p.close_force,
                force_tolerance=p.force_tolerance, lift_height=p.lift_height,
                close_aperture=p.close_aperture, close_speed=p.close_speed,
                close_timeout=p.close_timeout, min_held_aperture=p.min_held_aperture,
                verify_visually=p.verify_visually, empty_close=p.empty_close, label=p.label,
                drop_zone_px=p.drop_zone_px, camera_floor=p.close_camera_floor,
                unstick_effort=p.unstick_effort, unstick_step=p.unstick_step,
                unstick_press=p.unstick_press, pinch_squeeze=p.pinch_squeeze,
                pinch_firm=p.pinch_firm,
                pinch_aperture=pinch),
            self.safety,
            self._tips if p.verify_visually else None))

    @handles(GraspPhase.CLOSE, GraspPhase.LIFT)
    def _close_and_lift(self, obs: Observation) -> Outcome | None:
        """Run the :class:`CloseAndLift` child; once it has looked, hold on or try again."""
        p = self.params
        c = self._closing
        assert c is not None
        step = c.run_for(self, obs)
        if c.closed_aperture is not None:
            self._closed_aperture = c.closed_aperture
        if not step.succeeded:
            return step.outcome
        self._evidence = c.evidence
        if c.held:
            self._hold_aperture = obs.robot.positions.get("gripper")
            self.enter(GraspPhase.HOLD)
            return None
        if self._attempt < p.attempts:
            self._retry(c.seen)
            return None
        tried = f" on each of {p.attempts} closes" if p.attempts > 1 else ""
        return fail(Reason.NOT_GRASPED, c.miss + tried)

    def _held(self, obs: Observation) -> bool:
        """False when the aperture collapsed (if calibrated) or the object lies where it was."""
        p = self.params
        assert self._det is not None
        return not collapsed(obs.robot.positions.get("gripper", 0.0), p.min_held_aperture) and not (
            p.verify_visually and where_it_lay(self._det, obs.frame, self.centroid, p.label,
                                               p.drop_zone_px) is not None)

    def _retry(self, seen: Detection | None) -> None:
        """Prepare another close (:attr:`GraspParams.attempts`): look for the object while the
        gripper is still up and closed (the view in which the lift just saw it; opened, the
        fingertips can hide it), then open; ``seen`` is the lift check's sighting."""
        self._attempt += 1
        self._within = 0
        self._q_ref = None
        if self.servo is not None:
            self.servo.reset()
        self._watch = ContactWatch(self.params.contact_lost_time)
        self._sight.restart(seen, tries=1)
        self._touched_to_look = False
        self._opening = False
        self.enter(GraspPhase.REOPEN)

    @handles(GraspPhase.REOPEN)
    def _reopen(self, obs: Observation) -> Outcome | None:
        p = self.params
        if not self._opening:
            if len(self._sight.found) < 3:
                self._sight.look(obs.frame, self._tips.silhouette(obs))
            if not self._located() and self._sight.tries < p.detect_frames:
                return None
            if self._open_to is not None:
                self.command("gripper", self._open_to)
            self._opening = True
            self._opened_at = self.phase_time
            return None
        ap = obs.robot.positions.get("gripper")
        opened = ap is not None and self._open_to is not None and abs(ap - self._open_to) < 2e-3
        waited = self.phase_time - self._opened_at
        if (opened and not obs.robot.moving) or waited > p.reopen_timeout:
            if len(self._sight.found) >= 3:
                self._start_contact()
            else:
                self._sight.restart()
                self.enter(GraspPhase.DETECT)
        return None

    @handles(GraspPhase.HOLD)
    def _hold(self, obs: Observation) -> Outcome | None:
        p = self.params
        ap = obs.robot.positions.get("gripper", 0.0)
        held_for = self.phase_time
        ref = self._hold_aperture
        if p.hold_slip is not None and ref is not None and abs(ap - ref) > p.hold_slip:
            return fail(Reason.DROPPED, f"the object slipped out after {held_for:.1f} s of "
                        f"holding: the aperture moved from {ref * 1000:.2f} to "
                        f"{ap * 1000:.2f} mm")
        if not self._held(obs):
            return fail(Reason.DROPPED, f"the object dropped after {held_for:.1f} s of holding "
                        f"(aperture {ap * 1000:.1f} mm)")
        if self.phase_time >= p.hold_time:
            return succeed(f"holding the object {p.lift_height * 100:.0f} cm up for "
                           f"{p.hold_time:.1f} s")
        return None

    def _metrics(self) -> dict[str, Metric]:
        m: dict[str, Metric] = {
            "label": self.detection.label if self.detection else self.params.label,
            "servo_error_px": self._servo_error,
            "closed_aperture_m": self._closed_aperture,
            "hold_aperture_m": self._hold_aperture,
            "phase_reached": self.phase,
            "attempts": self._attempt,
        }
        if self.params.empty_close is not None and self._evidence is not None:
            m["held_evidence"] = self._evidence.detail
        if self.centroid is not None:
            m["centroid_u"], m["centroid_v"] = float(self.centroid[0]), float(self.centroid[1])
        if self.jacobian is not None:
            m["jacobian_updates"] = self.jacobian.updates
        if self._align is not None and self._align.done:
            m["wrist_turns"] = self._align.done
        if self._blind_steps:
            m["blind_steps"] = self._blind_steps
        sticks = self._closing.sticks if self._closing is not None else None
        if sticks is not None:
            m["close_stuck_frames"] = sticks.stuck_frames
            m["close_grip"] = str(sticks.state)
        obs = self._last_obs
        if obs is not None and obs.truth is not None and self.detection is not None:
            lab = self.detection.label
            m["gt_held"] = obs.truth.held.get(lab)
            pose = obs.truth.objects.get(lab)
            if pose is not None:
                m["gt_object_z"] = float(pose[2])
        return m
