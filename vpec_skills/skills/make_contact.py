"""MakeContact: lower until contact, regulate the force, succeed once it stays within tolerance.

Also :class:`ForceRegulator`, the lift-force loop that TracePath and GraspSmallObject reuse to
hold a force while they move.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vpec_skills.control import (
    BangBangController,
    ForceController,
    ForcePlant,
    PIController,
    design_pi,
)
from vpec_skills.errors import InvalidInputError
from vpec_skills.fusion import ForceFusion
from vpec_skills.skills.base import (
    Metric,
    Observation,
    Reason,
    Safety,
    Skill,
    _Outcome,
    fail,
    lift_full_effort,
    succeed,
)

CONTROLLERS = ("bangbang", "pi")
FIT_LAGS = 3
"""Most frames of estimation delay the stiffness fit tries."""
FIT_DELAY = 0.1
"""Longest estimation delay (s) the fit tries: 3 frames at 30 Hz, 1 at 12 Hz. On the force
trials at 12 Hz, lags up to 3 frames (0.25 s) reached 46 of 50 targets, up to 1 frame 50."""


def fit_lagged_stiffness(
    samples: Sequence[tuple[Sequence[float], float]], min_correlation: float = 0.5,
    max_lag: int = FIT_LAGS,
) -> float | None:
    """Contact stiffness (N/m) from (recent lifts, newest first; force) samples, or None.

    For each lag up to ``max_lag`` the force is regressed on the lift that many frames
    earlier; the lag whose pairs correlate most negatively (at ``-min_correlation`` or better)
    is used, once its pairs span more than 0.6 N and 0.5 mm over at least 4 samples. Only
    samples with every lag's lift count, so the lags are compared on the same forces.
    """
    full = [(z, f) for z, f in samples if len(z) > max_lag]
    f = np.array([s[1] for s in full])
    if len(full) < 4 or np.ptp(f) <= 0.6:
        return None
    best: tuple[float, float] | None = None
    for lag in range(max_lag + 1):
        z = np.array([s[0][lag] for s in full])
        if np.ptp(z) <= 5e-4:
            continue
        r = float(np.corrcoef(z, f)[0, 1])
        if r <= -min_correlation and (best is None or r < best[0]):
            best = (r, -float(np.polyfit(z, f, 1)[0]))
    if best is None or best[1] <= 10:
        return None
    return float(np.clip(best[1], 20.0, 1e5))


@dataclass(frozen=True)
class ForceParams:
    """How the lift regulates force (shared by every skill that presses).

    Attributes:
        controller: "bangbang" (the paper's) or "pi" (designed with python-control).
        deadband: bang-bang deadband (N); default a third of the tolerance.
        fine_step: bang-bang step near the target (m); default from the contact stiffness.
        coarse_step: largest bang-bang step far from the target (m); once the stiffness is
            known the step is also capped to change the force by at most half the coarse band.
        coarse_band: error (N) beyond which the coarse step is used.
        stiffness: contact stiffness (N/m) for the fine step and the PI design; default
            estimated from the first frames in contact.
        lift_tau: time constant of the lift's response (s), for the PI design.
        max_lead: how far the lift target may run ahead of the measured lift (m).
        dead_time: seconds from a lift command to the frame that shows it, for the
            predictor that keeps the loop from stepping again before it sees its last step;
            default the context's command latency plus one frame plus ``lift_tau``.
        stiffness_margin: once the stiffness is known, the steps (and PI gains) are sized
            for this multiple of it. A skill that slides or closes while pressing sees the
            estimate swing more than the force (the pose changes the picture, not only the
            press), so the loop's gain exceeds what the first contact measured; 1 sizes the
            steps for that measurement exactly.
    """

    controller: str = "bangbang"
    deadband: float | None = None
    fine_step: float | None = None
    coarse_step: float = 0.0004
    coarse_band: float = 0.8
    stiffness: float | None = None
    lift_tau: float = 0.1
    max_lead: float = 0.0015
    dead_time: float | None = None
    stiffness_margin: float = 1.0

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise InvalidInputError(
                f"unknown force controller {self.controller!r}; choose one of {CONTROLLERS}"
            )
        if self.stiffness is not None and self.stiffness <= 0:
            raise InvalidInputError(f"stiffness must be positive, got {self.stiffness}")
        if self.dead_time is not None and not 0 <= self.dead_time < 5:
            raise InvalidInputError(f"dead_time must lie in [0, 5) s, got {self.dead_time}")
        if not self.stiffness_margin >= 1.0:
            raise InvalidInputError(
                f"stiffness_margin must be at least 1, got {self.stiffness_margin}"
            )


class ForceRegulator:
    """Drives the lift so the filtered force follows a target; estimates stiffness on the way.

    The lift target is kept here (not re-read from the robot each step), bounded to stay within
    ``max_lead`` of the measured lift, so a lagging or loaded lift neither winds up nor drifts.
    On a frame with no usable estimate (``raw_force`` is nan) the lift holds its reference: the
    filter's prediction is not a measurement to press on.
    """

    DEFAULT_STIFFNESS = 1000.0

    def __init__(self, skill: Skill[Any], params: ForceParams, tolerance: float) -> None:
        self.skill = skill
        self.p = params
        self.tolerance = tolerance
        self.deadband = params.deadband if params.deadband is not None else tolerance / 3.0
        self.stiffness = params.stiffness
        self._samples: list[tuple[tuple[float, ...], float]] = []
        self._lifts: deque[float] = deque(maxlen=FIT_LAGS + 1)
        self._sent: deque[tuple[float, float]] = deque()
        self.lift_ref: float | None = None
        self.controller: ForceController = self._make_controller()

    @property
    def _fusion(self) -> ForceFusion | None:
        ctx = self.skill.ctx
        return ctx.fusion if ctx is not None else None

    def _make_controller(self) -> ForceController:
        margin = self.p.stiffness_margin if self._fusion is None else 1.0
        k = self.DEFAULT_STIFFNESS if self.stiffness is None else self.stiffness * margin
        if self.p.controller == "pi":
            dt = 1.0 / 30.0
            gains, _ = design_pi(ForcePlant(stiffness=k, tau=self.p.lift_tau, delay_frames=1), dt)
            return PIController(gains, max_step=self.p.coarse_step)
        fine = self.p.fine_step
        if fine is None:
            fine = min(self.p.coarse_step, max(5e-5, 1.2 * self.deadband / k))
        coarse = self.p.coarse_step
        if self.stiffness is not None:
            coarse = min(coarse, 0.5 * self.p.coarse_band / k)
        return BangBangController(
            deadband=self.deadband,
            fine_step=fine,
            coarse_step=max(coarse, fine),
            coarse_band=self.p.coarse_band,
        )

    def known_params(self, fp: ForceParams) -> ForceParams:
        """``fp`` with the stiffness measured so far filled in, unless ``fp`` names one, so a
        sub-skill starts from what this one has learnt."""
        k = self.stiffness
        return fp if k is None or fp.stiffness is not None else dataclasses.replace(fp, stiffness=k)

    def set_stiffness(self, stiffness: float | None) -> None:
        """Use a known contact stiffness (N/m) and re-derive the controller from it."""
        if stiffness is None or stiffness <= 0:
            return
        self.stiffness = float(stiffness)
        self.controller = self._make_controller()

    def observe_stiffness(self, obs: Observation) -> None:
        """Collect (lift, force) pairs in contact and fit the stiffness once they span enough.

        The estimate answers the lift a frame or more late (camera, network, filter), so each
        force is paired with the lift up to :data:`FIT_DELAY` before it and the lag whose
        pairs line up best (most negative correlation) gives the fit. Unlagged, the force that
        still rises after the lift has turned back up flattens it: in a sim grasp it read
        211 N/m where the lagged fit reads 3,618 N/m, and steps sized for that limit-cycled.
        """
        if self.p.stiffness is not None or self.stiffness is not None:
            return
        fusion = self._fusion
        if fusion is not None:
            if fusion.touching:
                self.set_stiffness(fusion.scale * fusion.compliance.stiffness)
            return
        lift = obs.robot.positions.get("lift")
        if lift is None:
            return
        self._lifts.appendleft(lift)
        if math.isnan(obs.state.raw_force) or not obs.state.contact:
            return
        self._samples.append((tuple(self._lifts), obs.state.raw_force))
        dt = obs.dt if obs.dt > 0 else 1.0 / 30.0
        lags = min(FIT_LAGS, max(1, round(FIT_DELAY / dt)))
        k = fit_lagged_stiffness(self._samples, max_lag=lags)
        if k is not None:
            self.set_stiffness(k)

    def dead_time(self, obs: Observation) -> float:
        """Seconds from a command to the frame that shows its effect: the context's
        command latency, one frame, and the lift's response."""
        if self.p.dead_time is not None:
            return self.p.dead_time
        latency = self.skill.ctx.latency if self.skill.ctx is not None else 0.0
        dt = obs.dt if obs.dt > 0 else 1.0 / 30.0
        return latency + dt + self.p.lift_tau

    def predicted_force(self, obs: Observation, lift: float) -> float:
        """The force (N) once the lift travel still in flight has reached the contact.

        The frame shows the press as it was when it was taken, and a command acts a latency
        later; stepping on the seen force alone keeps stepping while earlier steps are on
        their way, and limit-cycles. The travel still in flight is added at the contact's
        stiffness (a Smith predictor): what the lift's encoder has not yet reached of its
        reference, but no more than the steps sent within the dead time, so a lift that sags
        under load (a steady offset from its reference) is not taken for travel to come.
        """
        assert self.lift_ref is not None
        window = self.dead_time(obs)
        while self._sent and obs.t - self._sent[0][0] >= window - 1e-9:
            self._sent.popleft()
        recent = sum(d for _, d in self._sent)
        pending = self.lift_ref - lift
        inflight = math.copysign(min(abs(pending), abs(recent)), recent)
        if pending * recent <= 0:
            inflight = 0.0
        k = self.DEFAULT_STIFFNESS if self.stiffness is None else self.stiffness
        return obs.state.force - k * inflight

    def step(self, obs: Observation, target: float, rise_only: bool = False) -> float:
        """Command the lift for this frame; returns the displacement asked for (m, + = up).

        ``rise_only`` never lowers the lift: while the gripper closes on the fused sense the
        lift then moves one way only, so the carriage's friction stays where it is and the
        lift's effort keeps telling the press's changes (:mod:`vpec_skills.fusion`).
        """
        lift = obs.robot.positions.get("lift")
        if lift is None:
            raise InvalidInputError("the driver reports no lift position")
        if self.lift_ref is None:
            self.lift_ref = lift
        self.observe_stiffness(obs)
        if math.isnan(obs.state.raw_force):
            self.skill.command("lift", self.lift_ref)
            return 0.0
        dt = obs.dt if obs.dt > 0 else 1.0 / 30.0
        delta = self.controller.update(target, self.predicted_force(obs, lift), dt)
        if rise_only:
            delta = max(0.0, delta)
        ref = self.lift_ref + delta
        lead = self.p.max_lead
        before = self.lift_ref
        self.lift_ref = float(np.clip(ref, lift - lead, lift + lead))
        if self.lift_ref != before:
            self._sent.append((obs.t, self.lift_ref - before))
        self.skill.command("lift", self.lift_ref)
        return delta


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
        force: how the lift regulates force.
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
    force: ForceParams = field(default_factory=ForceParams)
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


class MakeContact(Skill[MakeContactParams]):
    """Lower the gripper until contact, then regulate force until it settles at the target.

    Example::

        result = MakeContact(target_force=3.0, tolerance=0.3, max_force=8.0).run(ctx)
    """

    name = "make_contact"
    Params = MakeContactParams

    def __init__(
        self,
        params: MakeContactParams | None = None,
        safety: Safety | None = None,
        **kwargs: Any,
    ) -> None:
        if params is None and isinstance(kwargs.get("force"), dict):
            kwargs["force"] = ForceParams(**kwargs["force"])
        super().__init__(params, safety, **kwargs)
        if safety is None:
            self.safety = Safety(max_force=self.params.max_force, timeout=self.params.timeout)
        self.regulator: ForceRegulator | None = None

    def _begin(self) -> None:
        self.regulator = ForceRegulator(self, self.params.force, self.params.tolerance)
        self._lift0: float | None = None
        self._t_contact: float | None = None
        self._lift_contact: float | None = None
        self._t_in_band: float | None = None
        self._band_errors: list[float] = []
        self._last_obs: Observation | None = None
        self._effort0: float | None = None
        self._felt: float | None = None
        self.phase = "approach"

    def _step(self, obs: Observation) -> _Outcome | None:
        p = self.params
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
        if self.phase == "approach":
            if obs.state.contact:
                self.phase = "regulate"
                self._t_contact = self.elapsed
                self._lift_contact = lift
                reg.lift_ref = lift
            else:
                reg.observe_stiffness(obs)
                if self._lift0 - lift > p.max_descent:
                    return fail(
                        Reason.NO_CONTACT,
                        f"no contact after lowering {self._lift0 - lift:.3f} m "
                        f"(max_descent {p.max_descent} m)",
                    )
                dt = obs.dt if obs.dt > 0 else 1.0 / 30.0
                assert reg.lift_ref is not None
                if obs.pressure is None:
                    reg.lift_ref = max(reg.lift_ref, lift)
                else:
                    speed = self._descent_speed(lift)
                    reg.lift_ref = max(reg.lift_ref - speed * dt,
                                       lift - max(p.force.max_lead, 2.0 * speed * dt))
                self.command("lift", reg.lift_ref)
                if self.ctx is not None:
                    self.ctx.annotate(target_force=p.target_force)
                return None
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
        dt = self._last_obs.dt if self._last_obs is not None and self._last_obs.dt > 0 else 1 / 30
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
        m["controller"] = p.force.controller
        return m
