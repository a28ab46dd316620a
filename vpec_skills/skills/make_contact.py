"""MakeContact: lower until contact, regulate the force, succeed once it stays within tolerance.

The force hold it regulates with (:class:`~vpec_skills.control.ForceRegulator`) is the one
every pressing skill shares.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from vpec_skills.control import ForceParams, ForceRegulator
from vpec_skills.errors import InvalidInputError
from vpec_skills.skills.compose import handles
from vpec_skills.skills.context import Observation
from vpec_skills.skills.result import Metric, Outcome, Reason, fail, succeed
from vpec_skills.skills.safety import Safety, lift_full_effort
from vpec_skills.skills.skill import Skill


@dataclass(frozen=True)
class MakeContactParams:
    """Parameters of :class:`MakeContact`.

    Attributes:
        target_force: force to reach (N).
        tolerance: the band around the target the reported force lies in (N).
        max_force: safety ceiling (N).
        settle_time: frame time the filtered force must stay within tolerance before the
            target is reported (s).
        settle_band: how close to the target the filtered force must average over the last
            ``settle_time`` (N); default half the tolerance, so a force still creeping up
            through the band's edge is not reported as reached.
        approach_speed: lift descent speed before contact (m/s); the lift holds still on a
            frame with no usable estimate, so a blind approach does not keep pressing.
        touch_speed: descent speed (m/s) within ``slow_zone`` of a known surface (the
            fused sense's surface: a calibration, or an earlier touch nearby), so the first
            touch is light; far above it the lift comes down at ``approach_speed``.
        slow_zone: how far above a known surface (m) the descent slows to ``touch_speed``.
        max_descent: give up (NO_CONTACT) after lowering this far without contact (m).
        timeout: frame-time budget (s).
        force_params: how the lift regulates force.
        effort_check: before success, the lift's own effort must account for at least this
            fraction of the estimated force (where the driver tells the lift's full-scale
            effort), so pressure seen on a distractor with the gripper in the air is not
            taken for contact (UNCONFIRMED); 0 turns the check off. A press no larger than twice
            the driver's ``effort_margin`` (what its effort carries besides the press: a
            Stretch's carriage friction, which a reversal shifts both ways) is not checked,
            since its effort cannot tell it.
    """

    target_force: float = 3.0
    tolerance: float = 0.3
    max_force: float = 8.0
    settle_time: float = 0.6
    settle_band: float | None = None
    approach_speed: float = 0.01
    touch_speed: float = 0.002
    slow_zone: float = 0.015
    max_descent: float = 0.15
    timeout: float = 30.0
    force_params: ForceParams = field(default_factory=ForceParams)
    effort_check: float = 0.3

    def __post_init__(self) -> None:
        if not 0 <= self.effort_check <= 1:
            raise InvalidInputError(f"effort_check must lie in [0, 1], got {self.effort_check}")
        if not self.target_force > 0:
            raise InvalidInputError(f"target_force must be positive, got {self.target_force} N")
        if not self.tolerance > 0:
            raise InvalidInputError(f"tolerance must be positive, got {self.tolerance} N")
        if self.target_force + self.tolerance >= self.max_force:
            raise InvalidInputError(
                f"target_force + tolerance ({self.target_force + self.tolerance} N) must stay "
                f"below max_force ({self.max_force} N)"
            )
        if self.settle_band is not None and not 0 < self.settle_band <= self.tolerance:
            raise InvalidInputError(
                f"settle_band must lie in (0, tolerance], got {self.settle_band} N")
        if (self.approach_speed <= 0 or self.touch_speed <= 0 or self.max_descent <= 0
                or self.settle_time < 0 or self.slow_zone < 0):
            raise InvalidInputError("approach_speed, touch_speed, max_descent must be > 0, "
                                    "settle_time and slow_zone >= 0")


class ContactPhase(enum.StrEnum):
    """The phases of :class:`MakeContact`, in order."""

    APPROACH = "approach"
    """Lower toward the surface until the camera sees contact."""
    REGULATE = "regulate"
    """Regulate the force until it has settled at the target."""


class MakeContact(Skill[MakeContactParams]):
    """Lower the gripper until contact, then regulate force until it settles at the target.

    Example::

        result = MakeContact(target_force=3.0, tolerance=0.3, max_force=8.0).run(ctx)
    """

    name = "make_contact"
    Params = MakeContactParams
    Phase = ContactPhase
    regulator: ForceRegulator | None = None

    def default_safety(self) -> Safety:
        """The ceiling at ``max_force`` and the budget ``timeout``."""
        return Safety(max_force=self.params.max_force, timeout=self.params.timeout)

    def _begin(self) -> None:
        self.regulator = self.force_hold(self.params.force_params, self.params.tolerance)
        self._lift0: float | None = None
        self._t_contact: float | None = None
        self._lift_contact: float | None = None
        self._t_in_band: float | None = None
        self._band_errors: list[float] = []
        self._last_obs: Observation | None = None
        self._effort0: float | None = None
        self._felt: float | None = None
        self.enter(ContactPhase.APPROACH)

    def _step(self, obs: Observation) -> Outcome | None:
        reg = self.regulator
        assert reg is not None
        self._last_obs = obs
        lift = obs.robot.positions.get("lift")
        if lift is None:
            return fail(Reason.DRIVER_ERROR, "the driver reports no lift position")
        if self._lift0 is None:
            self._lift0 = lift
            reg.lift_ref = lift
            self._effort0 = obs.robot.efforts.get("lift")
        return self.step_phase(obs)

    @handles(ContactPhase.APPROACH)
    def _approach(self, obs: Observation) -> Outcome | None:
        p = self.params
        reg = self.regulator
        lift = obs.robot.positions["lift"]
        assert reg is not None and reg.lift_ref is not None and self._lift0 is not None
        if obs.state.contact:
            self.enter(ContactPhase.REGULATE)
            self._t_contact = self.elapsed
            self._lift_contact = lift
            reg.lift_ref = lift
            return self._regulate(obs)
        reg.observe_stiffness(obs)
        if self._lift0 - lift > p.max_descent:
            return fail(
                Reason.NO_CONTACT,
                f"no contact after lowering {self._lift0 - lift:.3f} m "
                f"(max_descent {p.max_descent} m)",
            )
        dt = self.frame_dt(obs)
        if obs.pressure is None:
            reg.lift_ref = max(reg.lift_ref, lift)
        else:
            speed = self._descent_speed(lift)
            reg.lift_ref = max(reg.lift_ref - speed * dt,
                               lift - max(p.force_params.max_lead, 2.0 * speed * dt))
        self.command("lift", reg.lift_ref)
        if self.ctx is not None:
            self.ctx.annotate(target_force=p.target_force)
        return None

    @handles(ContactPhase.REGULATE)
    def _regulate(self, obs: Observation) -> Outcome | None:
        p = self.params
        reg = self.regulator
        assert reg is not None
        reg.step(obs, p.target_force)
        if self.ctx is not None:
            self.ctx.annotate(target_force=p.target_force)
        err = obs.state.force - p.target_force
        if abs(err) > p.tolerance:
            self._t_in_band = None
            self._band_errors.clear()
            return None
        if self._t_in_band is None:
            self._t_in_band = self.elapsed
        self._band_errors.append(err)
        if self.elapsed - self._t_in_band < p.settle_time or not self._settled():
            return None
        self._felt = self._felt_force(obs)
        margin = self.ctx.driver.effort_margin if self.ctx else 0.0
        if (self._felt is not None and obs.state.force > 2.0 * margin
                and self._felt < p.effort_check * obs.state.force):
            return fail(
                Reason.UNCONFIRMED,
                f"the estimate says {obs.state.force:.2f} N but the lift's effort "
                f"accounts for {self._felt:.2f} N: pressure seen without contact?",
            )
        return succeed(
            f"force {obs.state.force:.2f} N held within {p.tolerance} N of "
            f"{p.target_force} N for {p.settle_time} s"
        )

    def _descent_speed(self, lift: float) -> float:
        """``approach_speed`` far above a known surface, ``touch_speed`` near it."""
        p = self.params
        fusion = self.ctx.fusion if self.ctx is not None else None
        if fusion is None or fusion.surface is None or not math.isfinite(fusion.surface_std):
            return p.approach_speed
        slow_from = fusion.surface + p.slow_zone + 3.0 * fusion.surface_std
        return p.touch_speed if lift <= slow_from else p.approach_speed

    def _settled(self) -> bool:
        """Whether the in-band frames of the settle window average within the settle band:
        a force still creeping up through the band's edge averages outside it, while a noisy
        estimate around the target averages in."""
        p = self.params
        band = p.tolerance / 2.0 if p.settle_band is None else p.settle_band
        dt = self.frame_dt(self._last_obs) if self._last_obs is not None else self.period
        n = max(1, round(p.settle_time / dt))
        recent = list(self._band_errors)[-n:]
        return abs(sum(recent) / len(recent)) <= band

    def _felt_force(self, obs: Observation) -> float | None:
        """The press (N) the lift's effort change since the start tells, where it can."""
        if self.params.effort_check <= 0 or self.ctx is None or self._effort0 is None:
            return None
        full = lift_full_effort(self.ctx.driver)
        now = obs.robot.efforts.get("lift")
        if now is None or full is None:
            return None
        return abs(now - self._effort0) * full

    def _metrics(self) -> dict[str, Metric]:
        p = self.params
        m: dict[str, Metric] = {"target_force": p.target_force, "tolerance": p.tolerance}
        obs = self._last_obs
        reg = self.regulator
        if obs is not None:
            m["force"] = obs.state.force
            m["force_error"] = obs.state.force - p.target_force
            if obs.truth is not None:
                m["gt_force"] = obs.truth.force
                m["gt_force_error"] = obs.truth.force - p.target_force
                m["estimate_error"] = obs.state.force - obs.truth.force
        m["felt_force"] = self._felt
        m["time_to_contact"] = self._t_contact
        m["contact_lift"] = self._lift_contact
        m["stiffness"] = reg.stiffness if reg is not None else None
        m["controller"] = p.force_params.controller
        return m
