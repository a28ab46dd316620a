"""TracePath: keep a force while image-based visual servoing moves the contact along a path.

It makes contact and takes or probes the image Jacobian (an
:class:`~vpec_skills.skills.acquire.AcquireContact` child), then servos the chosen image point
(:mod:`vpec_skills.skills.points`) along the path.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vpec_skills.control import ForceParams, IBVSServo, ImageJacobian
from vpec_skills.errors import InvalidInputError
from vpec_skills.pressure import apply_homography
from vpec_skills.skills.acquire import AcquireContact, AcquireParams
from vpec_skills.skills.compose import ContactWatch, handles
from vpec_skills.skills.context import Observation, joint_positions
from vpec_skills.skills.points import (
    POINTS,
    point_along,
    polyline_distance,
    px_per_metre,
    servo_point,
    truth_point,
)
from vpec_skills.skills.probe_jacobian import ProbeParams
from vpec_skills.skills.result import Metric, Outcome, Reason, fail, succeed
from vpec_skills.skills.safety import Safety
from vpec_skills.skills.skill import Skill
from vpec_skills.types import FloatArray


@dataclass(frozen=True)
class TracePathParams:
    """Parameters of :class:`TracePath`.

    Attributes:
        waypoints: the path, (u, v) pixels or (x, y) surface metres (see ``units``).
        units: "px" or "m".
        force: force held while tracing (N).
        force_tolerance: tolerance for the initial contact (N).
        max_force: safety ceiling (N).
        speed: reference speed along the path (m/s on the surface).
        point: servoed image point ("peak", "fingertips", "cop"); the paper uses the maximum.
        relative: translate the path so it starts where the contact is.
        open_loop: command the joint path from the Jacobian alone, no feedback (Fig. 6).
        open_loop_mode: "stream" sends the joint path point by point at ``speed`` (the same
            timing as the closed loop); "segments" sends one joint move per waypoint, as a
            planner without feedback would, at the driver's own speed.
        jacobian: a known image Jacobian (2 x 2, px/m); "kinematic" = the rigid-robot one from
            the homography at the contact (see :func:`kinematic_jacobian`); None = probe it.
        gain: IBVS lambda (1/s).
        feedforward: add J^+ dT/dt for the moving target (closed loop only).
        max_speed: largest joint speed (m/s).
        deadband_px: IBVS deadband.
        broyden_alpha: online Jacobian update rate (0 disables it).
        final_tolerance_px: end when the point is this close to the last waypoint.
        final_dwell: at most this long (s) at the end to converge.
        contact_lost_time: contact may vanish this long (s) before CONTACT_LOST.
        probe: probing parameters.
        force_params: lift regulation.
        timeout: frame-time budget (s).
    """

    waypoints: tuple[tuple[float, float], ...] = ()
    units: str = "m"
    force: float = 2.0
    force_tolerance: float = 0.4
    max_force: float = 8.0
    speed: float = 0.01
    point: str = "peak"
    relative: bool = True
    open_loop: bool = False
    open_loop_mode: str = "stream"
    jacobian: tuple[tuple[float, float], tuple[float, float]] | str | None = None
    gain: float = 2.0
    feedforward: bool = True
    max_speed: float = 0.03
    deadband_px: float = 0.5
    broyden_alpha: float = 0.1
    final_tolerance_px: float = 2.0
    final_dwell: float = 2.0
    contact_lost_time: float = 0.5
    probe: ProbeParams = field(default_factory=ProbeParams)
    force_params: ForceParams = field(default_factory=ForceParams)
    timeout: float = 120.0

    def __post_init__(self) -> None:
        wp = np.asarray(self.waypoints, dtype=np.float64)
        if wp.ndim != 2 or wp.shape[1] != 2 or len(wp) < 2:
            raise InvalidInputError(f"waypoints must be at least two (a, b) pairs, got {wp.shape}")
        if not np.all(np.isfinite(wp)):
            raise InvalidInputError("waypoints contain NaN or infinity")
        if isinstance(self.jacobian, str) and self.jacobian != "kinematic":
            raise InvalidInputError(f"jacobian must be a 2x2 matrix or 'kinematic', got "
                                    f"{self.jacobian!r}")
        if self.open_loop_mode not in ("stream", "segments"):
            raise InvalidInputError(
                f"open_loop_mode must be 'stream' or 'segments', got {self.open_loop_mode!r}"
            )
        if self.units not in ("px", "m"):
            raise InvalidInputError(f"units must be 'px' or 'm', got {self.units!r}")
        if self.point not in POINTS:
            raise InvalidInputError(f"unknown point {self.point!r}; choose one of {POINTS}")
        if self.speed <= 0 or self.gain <= 0:
            raise InvalidInputError("speed and gain must be positive")
        if self.force + self.force_tolerance >= self.max_force:
            raise InvalidInputError("force + force_tolerance must stay below max_force")


def square(
    side: float = 0.08, start: tuple[float, float] = (0.0, 0.0)
) -> list[tuple[float, float]]:
    """A closed square path (the paper's 8 cm square), counter-clockwise from ``start``."""
    x, y = start
    return [(x, y), (x + side, y), (x + side, y + side), (x, y + side), (x, y)]


class TracePhase(enum.StrEnum):
    """The phases of :class:`TracePath`, in order."""

    CONTACT = "contact"
    PROBE = "probe"
    START = "start"
    TRACE = "trace"


class TracePath(Skill[TracePathParams]):
    """Trace ``waypoints`` with the contact while holding ``force``; report the tracking error.

    Example::

        r = TracePath(waypoints=square(0.08), units="m", force=2.0).run(ctx)
        r.metrics["rms_error_px"], r.metrics.get("gt_rms_error_m")
    """

    name = "trace_path"
    Params = TracePathParams
    Phase = TracePhase

    def __init__(
        self, params: TracePathParams | None = None, safety: Safety | None = None, **kw: Any
    ) -> None:
        if params is None and "waypoints" in kw:
            kw["waypoints"] = tuple(tuple(map(float, w)) for w in kw["waypoints"])
            if kw.get("jacobian") is not None and not isinstance(kw["jacobian"], str):
                kw["jacobian"] = tuple(tuple(map(float, r)) for r in kw["jacobian"])
        super().__init__(params, safety, **kw)
        self.jacobian: ImageJacobian | None = None

    def default_safety(self) -> Safety:
        """The ceiling at ``max_force`` and the budget ``timeout``."""
        return Safety(max_force=self.params.max_force, timeout=self.params.timeout)

    def _begin(self) -> None:
        p = self.params
        self.enter(TracePhase.CONTACT)
        self._acquire: AcquireContact | None = None
        self._servo_step: IBVSServo | None = None
        self._path_px: FloatArray | None = None
        self._path_len = 0.0
        self._t_trace: float | None = None
        self._watch = ContactWatch(p.contact_lost_time)
        self._q_ref: FloatArray | None = None
        self._q0: FloatArray | None = None
        self._T0: FloatArray | None = None
        self._speed_px = 0.0
        self._meas: list[tuple[float, float]] = []
        self._gt: list[tuple[float, float]] = []
        self._lag: list[float] = []
        self._homography: FloatArray | None = None
        self._t_end: float | None = None
        self._seg_q: list[FloatArray] | None = None
        self._seg_i = 0
        self._seg_sent = False
        self.regulator = self.force_hold(p.force_params, p.force_tolerance)
        if p.jacobian is not None and not isinstance(p.jacobian, str):
            self.jacobian = ImageJacobian(np.asarray(p.jacobian, dtype=np.float64))

    def _off_view(self, px: FloatArray, w: int, h: int) -> Outcome | None:
        """BAD_INPUT when a waypoint (as image points ``px``) lies outside the camera's view."""
        off = np.flatnonzero(
            (px[:, 0] < 0) | (px[:, 0] > w - 1) | (px[:, 1] < 0) | (px[:, 1] > h - 1)
        )
        if off.size == 0:
            return None
        i = int(off[0])
        wp = self.params.waypoints[i]
        return fail(
            Reason.BAD_INPUT,
            f"waypoint {i} {tuple(float(x) for x in wp)} {self.params.units} lies off the "
            f"surface in view (image point {tuple(round(float(x), 1) for x in px[i])}, "
            f"frame {w}x{h})",
        )

    def _absolute_off_view(self, obs: Observation) -> Outcome | None:
        p = self.params
        H = obs.state.homography if obs.state.homography is not None else obs.frame.homography
        if p.relative or (p.units == "m" and H is None):
            return None
        wp = np.asarray(p.waypoints, dtype=np.float64)
        px = apply_homography(H, wp) if (p.units == "m" and H is not None) else wp
        return self._off_view(px, *obs.frame.size)

    @handles(TracePhase.CONTACT, TracePhase.PROBE)
    def _contact(self, obs: Observation) -> Outcome | None:
        """Press at the force (unless already pressing at it), then take the Jacobian (an
        AcquireContact child)."""
        p = self.params
        if self._acquire is None:
            bad = self._absolute_off_view(obs)
            if bad is not None:
                return bad
            jacobian = "kinematic" if p.jacobian == "kinematic" else self.jacobian
            self._acquire = self.start_child(AcquireContact(AcquireParams(
                force=p.force, force_tolerance=p.force_tolerance, max_force=p.max_force,
                force_params=p.force_params, jacobian=jacobian, point=p.point, probe=p.probe,
                reuse_contact=True, contact_timeout=min(30.0, p.timeout)), self.safety))
        step = self._acquire.run_for(self, obs)
        if not step.succeeded:
            return step.outcome
        self.regulator.set_stiffness(self._acquire.stiffness)
        self.jacobian = self._acquire.jacobian
        assert self.jacobian is not None
        self._servo_step = IBVSServo(self.jacobian, p.gain, p.max_speed, p.deadband_px,
                                     p.broyden_alpha)
        self.enter(TracePhase.START)
        return None

    def _hold_force(self, obs: Observation) -> None:
        """Regulate the lift toward the tracing force (every frame of start and trace)."""
        self.regulator.step(obs, self.params.force)
        if self.ctx is not None:
            self.ctx.annotate(target_force=self.params.force)

    @handles(TracePhase.START)
    def _start_trace(self, obs: Observation) -> Outcome | None:
        p = self.params
        self._hold_force(obs)
        if obs.robot.moving:
            return None
        M = servo_point(obs.state, p.point)
        H = obs.state.homography if obs.state.homography is not None else obs.frame.homography
        if M is None:
            return fail(Reason.CONTACT_LOST, "no contact point to start the path from")
        if H is None and p.units == "m":
            return fail(Reason.BAD_INPUT, "surface waypoints need a calibrated camera (homography)")
        wp = np.asarray(p.waypoints, dtype=np.float64)
        if p.units == "m" and H is not None:
            if p.relative:
                start = apply_homography(np.linalg.inv(H), M)[0]
                wp = wp - wp[0] + start
            path = apply_homography(H, wp)
        else:
            path = wp - wp[0] + np.asarray(M) if p.relative else wp
        bad = self._off_view(path, *obs.frame.size)
        if bad is not None:
            return bad
        self._homography = None if H is None else np.asarray(H)
        self._path_px = path
        self._path_len = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
        scale = px_per_metre(H, M) if H is not None else 1000.0
        self._speed_px = p.speed * scale
        self._q0 = joint_positions(obs, self.params.probe.joints)
        self._q_ref = self._q0.copy()
        self._T0 = path[0].copy()
        self._t_trace = obs.t
        self.enter(TracePhase.TRACE)
        return None

    @handles(TracePhase.TRACE)
    def _trace(self, obs: Observation) -> Outcome | None:
        p = self.params
        self._hold_force(obs)
        assert self._path_px is not None and self._q_ref is not None and self.jacobian is not None
        assert self._t_trace is not None and self._q0 is not None and self._T0 is not None
        s = (obs.t - self._t_trace) * self._speed_px
        T = point_along(self._path_px, s)
        T_next = point_along(self._path_px, s + self._speed_px * max(obs.dt, self.period))
        M = servo_point(obs.state, p.point)
        if self._watch.lost(obs.t, obs.state.contact and M is not None):
            return fail(Reason.CONTACT_LOST, f"contact lost for {p.contact_lost_time} s")
        q = joint_positions(obs, self.params.probe.joints)
        if p.open_loop and p.open_loop_mode == "segments":
            return self._trace_segments(obs, q, M)
        if p.open_loop:
            self._q_ref = self._q0 + self.jacobian.pinv() @ (T_next - self._T0)
        elif M is not None:
            assert self._servo_step is not None
            ff = T_next - T if p.feedforward else None
            self._q_ref = self._servo_step.step(q, M, T, self._q_ref, self.frame_dt(obs), ff)
        for j, v in zip(p.probe.joints, self._q_ref, strict=True):
            self.command(j, float(v))  # type: ignore[arg-type]
        self._record(obs, M, T)
        return self._at_end(obs, s, M)

    def _trace_segments(
        self, obs: Observation, q: FloatArray, M: tuple[float, float] | None
    ) -> Outcome | None:
        """Open loop by segments: succeed once the last joint move has been reached."""
        assert self._path_px is not None
        done, T = self._segment_step(q)
        self._record(obs, M, T)
        if not done:
            return None
        err_end = math.inf if M is None else float(np.hypot(*(self._path_px[-1] - M)))
        return succeed(f"path sent as joint moves; end error {err_end:.1f} px")

    def _at_end(self, obs: Observation, s: float, M: tuple[float, float] | None) -> Outcome | None:
        """Success once the reference reached the path's end and the point did (or the dwell)."""
        p = self.params
        assert self._path_px is not None
        if s < self._path_len:
            return None
        if self._t_end is None:
            self._t_end = obs.t
        err_end = math.inf if M is None else float(np.hypot(*(self._path_px[-1] - M)))
        if err_end <= p.final_tolerance_px or (p.open_loop and not obs.robot.moving):
            return succeed(f"path traced; end error {err_end:.1f} px")
        if obs.t - self._t_end > p.final_dwell:
            return succeed(f"path traced; end error {err_end:.1f} px after the dwell")
        return None

    def _record(self, obs: Observation, M: tuple[float, float] | None, T: FloatArray) -> None:
        if M is not None:
            self._meas.append(M)
            self._lag.append(float(np.hypot(*(T - np.asarray(M)))))
        gt = truth_point(obs, self.params.point, M)
        if gt is not None:
            self._gt.append(gt)
        if self.ctx is not None:
            self.ctx.annotate(target_u=float(T[0]), target_v=float(T[1]))

    def _segment_step(self, q: FloatArray) -> tuple[bool, FloatArray]:
        """Open loop by segments: one joint move per waypoint; True once the last is reached."""
        assert self._path_px is not None and self._q0 is not None and self.jacobian is not None
        assert self._T0 is not None
        if self._seg_q is None:
            Jp = self.jacobian.pinv()
            self._seg_q = [self._q0 + Jp @ (P - self._T0) for P in self._path_px[1:]]
            self._seg_i, self._seg_sent = 0, False
        if self._seg_i >= len(self._seg_q):
            return True, self._path_px[-1]
        goal = self._seg_q[self._seg_i]
        if not self._seg_sent:
            for j, v in zip(self.params.probe.joints, goal, strict=True):
                self.command(j, float(v))  # type: ignore[arg-type]
            self._seg_sent = True
        elif float(np.max(np.abs(q - goal))) < 1e-3:
            self._seg_i += 1
            self._seg_sent = False
        return False, self._path_px[min(self._seg_i + 1, len(self._path_px) - 1)]

    def _metrics(self) -> dict[str, Metric]:
        m: dict[str, Metric] = {"open_loop": self.params.open_loop, "point": self.params.point}
        if self._path_px is not None and self._meas:
            d = polyline_distance(self._meas, self._path_px)
            m["rms_error_px"] = float(np.sqrt(np.mean(d**2)))
            m["max_error_px"] = float(d.max())
            m["rms_lag_px"] = float(np.sqrt(np.mean(np.square(self._lag))))
            m["path_length_px"] = self._path_len
            m["samples"] = len(d)
            if self._homography is not None:
                Hinv = np.linalg.inv(self._homography)
                path_m = apply_homography(Hinv, self._path_px)
                meas_m = apply_homography(Hinv, self._meas)
                dm = polyline_distance(meas_m, path_m)
                m["rms_error_m"] = float(np.sqrt(np.mean(dm**2)))
                if self._gt:
                    dg = polyline_distance(self._gt, path_m)
                    m["gt_rms_error_m"] = float(np.sqrt(np.mean(dg**2)))
                    m["gt_max_error_m"] = float(dg.max())
        if self.jacobian is not None:
            m["jacobian_updates"] = self.jacobian.updates
            for (i, j), v in np.ndenumerate(self.jacobian.J):
                m[f"J{i}{j}"] = float(v)
        return m

    @property
    def path_px(self) -> FloatArray | None:
        """The reference path in pixels, once tracing has started."""
        return self._path_px

    @property
    def measured_px(self) -> FloatArray:
        """The servoed point's positions during tracing (N, 2)."""
        return np.asarray(self._meas, dtype=np.float64).reshape(-1, 2)

    @property
    def truth_m(self) -> FloatArray:
        """Ground-truth centre of pressure on the surface during tracing (N, 2), if known."""
        return np.asarray(self._gt, dtype=np.float64).reshape(-1, 2)


def as_waypoints(points: Sequence[Sequence[float]]) -> tuple[tuple[float, float], ...]:
    """Normalise any (N, 2) sequence to the tuple form the params hold."""
    return tuple((float(a), float(b)) for a, b in points)
