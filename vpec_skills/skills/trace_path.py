"""TracePath: keep a force while image-based visual servoing moves the contact along a path.

It makes contact and takes or probes the image Jacobian (an
:class:`~vpec_skills.skills.acquire.AcquireContact` child), then servos the chosen image point
(:mod:`vpec_skills.skills.points`) along the path.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from vpec_skills.errors import InvalidInputError
from vpec_skills.skills.compose import ContactWatch, handles
from vpec_skills.skills.context import Observation
from vpec_skills.skills.points import (
    POINTS,
    point_along,
    polyline_distance,
    px_per_metre,
    servo_point,
    truth_point,
)
from vpec_skills.skills.result import Metric, Outcome, Reason, fail, succeed
from vpec_skills.skills.servo import ServoParams, ServoSkill
from vpec_skills.types import FloatArray, apply_homography


@dataclass(frozen=True)
class TracePathParams(ServoParams):
    """Parameters of :class:`TracePath`, beside those of :class:`ServoParams` (its ``force``
    is held while tracing).

    Attributes:
        waypoints: the path, (u, v) pixels or (x, y) surface metres (see ``units``).
        units: "px" or "m".
        speed: reference speed along the path (m/s on the surface).
        point: servoed image point ("peak", "fingertips", "cop"); the paper uses the maximum.
        relative: translate the path so it starts where the contact is.
        open_loop: command the joint path from the Jacobian alone, no feedback (Fig. 6).
        open_loop_mode: "stream" sends the joint path point by point at ``speed`` (the same
            timing as the closed loop); "segments" sends one joint move per waypoint, as a
            planner without feedback would, at the driver's own speed.
        feedforward: add J^+ dT/dt for the moving target (closed loop only).
        deadband_px: IBVS deadband (px).
        final_tolerance_px: end when the point is this close to the last waypoint (px).
        final_dwell: at most this long (s) at the end to converge.
    """

    waypoints: tuple[tuple[float, float], ...] = ()
    units: str = "m"
    speed: float = 0.01
    point: str = "peak"
    relative: bool = True
    open_loop: bool = False
    open_loop_mode: str = "stream"
    feedforward: bool = True
    deadband_px: float = 0.5
    final_tolerance_px: float = 2.0
    final_dwell: float = 2.0

    def __post_init__(self) -> None:
        super().__post_init__()
        wp = np.asarray(self.waypoints, dtype=np.float64)
        if wp.ndim != 2 or wp.shape[1] != 2 or len(wp) < 2:
            raise InvalidInputError(f"waypoints must be at least two (a, b) pairs, got {wp.shape}")
        if not np.all(np.isfinite(wp)):
            raise InvalidInputError("waypoints contain NaN or infinity")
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


class TracePath(ServoSkill[TracePathParams]):
    """Trace ``waypoints`` with the contact while holding ``force``; report the tracking error.

    Example::

        r = TracePath(waypoints=square(0.08), units="m", force=2.0).run(ctx)
        r.metrics["rms_error_px"], r.metrics.get("gt_rms_error_m")
    """

    name = "trace_path"
    Params = TracePathParams
    Phase = TracePhase

    def _begin(self) -> None:
        p = self.params
        self.enter(TracePhase.CONTACT)
        self.begin_servo()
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
        H = obs.homography
        if p.relative or (p.units == "m" and H is None):
            return None
        wp = np.asarray(p.waypoints, dtype=np.float64)
        px = apply_homography(H, wp) if (p.units == "m" and H is not None) else wp
        return self._off_view(px, *obs.frame.size)

    @handles(TracePhase.CONTACT, TracePhase.PROBE)
    def _contact(self, obs: Observation) -> Outcome | None:
        """Press at the force (unless already pressing at it), then take the Jacobian (an
        AcquireContact child)."""
        if self.acquire is None:
            bad = self._absolute_off_view(obs)
            if bad is not None:
                return bad
            self.start_acquire(self.params.point, reuse_contact=True)
        step = self.acquired(obs, self.params.deadband_px)
        if step.succeeded:
            self.enter(TracePhase.START)
        return step.outcome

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
        H = obs.homography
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
        self._q0 = self.joints(obs)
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
        q = self.joints(obs)
        if p.open_loop and p.open_loop_mode == "segments":
            return self._trace_segments(obs, q, M)
        if p.open_loop:
            self._q_ref = self._q0 + self.jacobian.pinv() @ (T_next - self._T0)
        elif M is not None:
            assert self.servo is not None
            ff = T_next - T if p.feedforward else None
            self._q_ref = self.servo.step(q, M, T, self._q_ref, self.frame_dt(obs), ff)
        self.command_joints(self._q_ref)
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
            self.command_joints(goal)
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
