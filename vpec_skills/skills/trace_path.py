"""TracePath: keep a force while image-based visual servoing moves the contact along a path.

Also :class:`ProbeJacobian`, the short probing motion that estimates the image Jacobian of the
base (x) and arm (y), and the helpers both TracePath and GraspSmallObject use to pick the
image point they servo (pressure maximum, fingertip mean, centre of pressure).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from vpec_skills.control import IBVSController, ImageJacobian
from vpec_skills.errors import InvalidInputError
from vpec_skills.pressure import apply_homography
from vpec_skills.skills.compose import ContactWatch, PhaseHandler
from vpec_skills.skills.context import Observation, joint_positions
from vpec_skills.skills.make_contact import ForceParams, ForceRegulator, MakeContact
from vpec_skills.skills.result import Metric, Outcome, Reason, fail, succeed
from vpec_skills.skills.safety import Safety
from vpec_skills.skills.skill import Skill
from vpec_skills.types import FloatArray, PressureState

POINTS = ("peak", "fingertips", "cop")


def servo_point(state: PressureState, point: str) -> tuple[float, float] | None:
    """The image point (u, v) a skill servos: "peak", "fingertips" (mean) or "cop".

    "peak" uses the filtered fingertip track nearest the raw pressure maximum, so it is smooth
    but still follows whichever tip presses hardest.
    """
    if point == "fingertips":
        return state.fingertip_mean
    if point == "cop":
        return state.cop
    if state.peak_max is None:
        return None
    tracks = [t for t in (state.left, state.right) if t is not None and t.missed == 0]
    if not tracks:
        return state.peak_max
    pu, pv = state.peak_max
    best = min(tracks, key=lambda t: (t.position[0] - pu) ** 2 + (t.position[1] - pv) ** 2)
    return best.position


def truth_point(
    obs: Observation, point: str, estimate_px: tuple[float, float] | None = None
) -> tuple[float, float] | None:
    """The ground-truth counterpart (surface m) of the servoed point, when the world knows it.

    "fingertips" = mean of the two true tip contacts (None while only one touches), "cop" = the
    true centre of pressure, "peak" =
    the true tip nearest the estimate (or the centre of pressure without one).
    """
    tr = obs.truth
    if tr is None:
        return None
    tips = np.asarray(tr.fingertips, dtype=np.float64).reshape(-1, 2)
    if point == "cop" or len(tips) == 0:
        return tr.cop
    if point == "fingertips":
        if len(tips) < 2:
            return None
        c = tips.mean(axis=0)
        return float(c[0]), float(c[1])
    H = obs.state.homography if obs.state.homography is not None else obs.frame.homography
    if estimate_px is None or H is None or len(tips) == 1:
        t0 = tips[0] if len(tips) == 1 else tips.mean(axis=0)
        return float(t0[0]), float(t0[1])
    est = apply_homography(np.linalg.inv(H), estimate_px)[0]
    best = tips[int(np.argmin(np.linalg.norm(tips - est, axis=1)))]
    return float(best[0]), float(best[1])


def polyline_distance(points: npt.ArrayLike, path: npt.ArrayLike) -> FloatArray:
    """Distance of each point (N, 2) to the polyline ``path`` (K, 2)."""
    P = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    L = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if len(L) == 1:
        out: FloatArray = np.linalg.norm(P - L[0], axis=1).astype(np.float64)
        return out
    a, b = L[:-1], L[1:]
    ab = b - a
    denom = np.maximum((ab**2).sum(1), 1e-12)
    t = np.clip(((P[:, None, :] - a[None]) * ab[None]).sum(2) / denom[None], 0.0, 1.0)
    proj = a[None] + t[..., None] * ab[None]
    d = np.linalg.norm(P[:, None, :] - proj, axis=2)
    return np.asarray(d.min(axis=1), dtype=np.float64)


def point_along(path: FloatArray, s: float) -> FloatArray:
    """The point at arc length ``s`` along ``path`` (clamped to its ends)."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    if len(seg) == 0 or s <= 0:
        return np.array(path[0], dtype=np.float64)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if s >= cum[-1]:
        return np.array(path[-1], dtype=np.float64)
    i = int(np.searchsorted(cum, s, side="right") - 1)
    f = (s - cum[i]) / max(seg[i], 1e-12)
    return np.asarray(path[i] + f * (path[i + 1] - path[i]), dtype=np.float64)


def px_per_metre(homography: npt.ArrayLike, at_px: npt.ArrayLike) -> float:
    """Local image scale (px per m) of the surface around an image point."""
    H = np.asarray(homography, dtype=np.float64)
    xy = apply_homography(np.linalg.inv(H), at_px)[0]
    d = 0.005
    pts = apply_homography(H, np.array([xy, xy + np.array([d, 0.0]), xy + np.array([0.0, d])]))
    return float(np.mean([np.linalg.norm(pts[1] - pts[0]), np.linalg.norm(pts[2] - pts[0])]) / d)


def kinematic_jacobian(
    homography: npt.ArrayLike,
    at_xy: npt.ArrayLike,
    axes: npt.ArrayLike = ((1.0, 0.0), (0.0, 1.0)),
) -> FloatArray:
    """Image Jacobian (2 x n, px/m) of joints that move the contact along surface ``axes``.

    ``axes`` has one row per joint: the surface direction (x, y) a unit joint motion moves the
    contact (base = +x, arm = +y by default). This is what a rigid robot with a calibrated
    camera would use; a soft gripper's contact does not follow it exactly.
    """
    H = np.asarray(homography, dtype=np.float64)
    xy = np.asarray(at_xy, dtype=np.float64).reshape(2)
    A = np.asarray(axes, dtype=np.float64).reshape(-1, 2)
    d = 1e-4
    p0 = apply_homography(H, xy)[0]
    cols = [(apply_homography(H, xy + d * a)[0] - p0) / d for a in A]
    return np.asarray(np.stack(cols, axis=1), dtype=np.float64)


def kinematic_at_contact(
    obs: Observation, point: str = "fingertips", joints: tuple[str, str] = ("base", "arm")
) -> ImageJacobian:
    """:func:`kinematic_jacobian` at the current contact point (needs a homography)."""
    H = obs.state.homography if obs.state.homography is not None else obs.frame.homography
    M = servo_point(obs.state, point) or obs.state.cop
    if H is None or M is None:
        raise InvalidInputError("a kinematic Jacobian needs a calibrated camera and a contact")
    xy = apply_homography(np.linalg.inv(H), M)[0]
    return ImageJacobian(kinematic_jacobian(H, xy), joints)


@dataclass(frozen=True)
class ProbeParams:
    """Parameters of :class:`ProbeJacobian`.

    Attributes:
        joints: the two joints probed (image Jacobian columns), default base x and arm y.
        distance: first probe displacement per joint (m); doubled while the image motion is
            below ``min_motion_px`` (a sticking fingertip), up to ``max_distance``.
        max_distance: largest probe displacement (m).
        min_motion_px: image motion a probe must produce to count.
        settle_frames: frames to wait after the joint stops before measuring.
        average_frames: frames averaged per measurement.
        point: image point observed ("peak", "fingertips", "cop").
        force: force held during probing (N), None = keep the force at start.
        force_params: lift regulation while probing.
        return_to_start: move each joint back after probing it.
        speed: joint speed of the probing motion (m/s), slow so the contact is not jerked.
        contact_lost_time: contact may vanish this long (s) before CONTACT_LOST.
        timeout: frame-time budget (s).
    """

    joints: tuple[str, str] = ("base", "arm")
    distance: float = 0.01
    max_distance: float = 0.04
    min_motion_px: float = 4.0
    settle_frames: int = 6
    average_frames: int = 4
    point: str = "fingertips"
    force: float | None = None
    force_params: ForceParams = field(default_factory=ForceParams)
    return_to_start: bool = True
    speed: float = 0.01
    contact_lost_time: float = 0.5
    timeout: float = 40.0


class ProbePhase(enum.StrEnum):
    """The phases of :class:`ProbeJacobian`, repeated for each probed joint."""

    AT_REST = "measure_at_rest"
    """Measure the contact point where the joint stands, then move it by the probe distance."""
    MOVED = "measure_moved"
    """Measure it again; a column of the Jacobian, or a longer probe if it barely moved."""


class ProbeJacobian(Skill[ProbeParams]):
    """Move each joint a little while holding force and watch the contact move in the image.

    Result metrics hold ``J`` (px per m, row-major) and the probe sizes; ``jacobian`` holds the
    :class:`ImageJacobian` after success.
    """

    name = "probe_jacobian"
    Params = ProbeParams

    def __init__(
        self, params: ProbeParams | None = None, safety: Safety | None = None, **kw: Any
    ) -> None:
        super().__init__(params, safety, **kw)
        if safety is None:
            self.safety = Safety(timeout=self.params.timeout)
        self.jacobian: ImageJacobian | None = None

    def _begin(self) -> None:
        p = self.params
        if p.point not in POINTS:
            raise InvalidInputError(f"unknown point {p.point!r}; choose one of {POINTS}")
        if not 0 < p.distance <= p.max_distance:
            raise InvalidInputError("probe distance must be > 0 and <= max_distance")
        self.regulator = ForceRegulator(self, p.force_params, tolerance=0.3)
        self._target_force: float | None = p.force
        self._joint_i = 0
        self._dist = p.distance
        self._wait = 0
        self._samples: list[tuple[float, float]] = []
        self._q0: dict[str, float] = {}
        self._m0: FloatArray | None = None
        self._cols: list[FloatArray] = []
        self._q_prev: FloatArray | None = None
        self._goal: tuple[str, float] | None = None
        self._cmd = 0.0
        self._watch = ContactWatch(p.contact_lost_time)
        self._dqs: list[float] = []
        self.enter(ProbePhase.AT_REST)

    def phase_handlers(self) -> Mapping[str, PhaseHandler]:
        """Each :class:`ProbePhase`'s measurement step."""
        return {ProbePhase.AT_REST: self._at_rest, ProbePhase.MOVED: self._moved}

    def _move(self, joint: str, start: float, goal: float) -> None:
        self._cmd = start
        self._goal = (joint, goal)

    def _measure(self, obs: Observation) -> FloatArray | None:
        pt = servo_point(obs.state, self.params.point)
        if pt is None:
            return None
        self._samples.append(pt)
        if len(self._samples) < self.params.average_frames:
            return None
        m = np.mean(np.array(self._samples), axis=0)
        self._samples = []
        return np.asarray(m, dtype=np.float64)

    def _step(self, obs: Observation) -> Outcome | None:
        p = self.params
        if self._target_force is None:
            self._target_force = max(obs.state.force, 0.5)
        self.regulator.step(obs, self._target_force)
        if self._watch.lost(obs.t, obs.state.contact):
            return fail(Reason.CONTACT_LOST, "contact lost while probing the image Jacobian")
        if self._goal is not None:
            self._stream(obs)
            return None
        joint = p.joints[self._joint_i]
        if obs.robot.positions.get(joint) is None:
            return fail(Reason.DRIVER_ERROR, f"the driver reports no {joint!r} position")
        if not self._settled(obs):
            return None
        return self.step_phase(obs)

    def _stream(self, obs: Observation) -> None:
        """Step the probing move's command toward its goal at ``speed``; measure after it."""
        assert self._goal is not None
        p = self.params
        dt = obs.dt if obs.dt > 0 else 1.0 / 30.0
        jn, goal = self._goal
        self._cmd += float(np.clip(goal - self._cmd, -p.speed * dt, p.speed * dt))
        self.command(jn, self._cmd)  # type: ignore[arg-type]
        if abs(goal - self._cmd) < 1e-9:
            self._goal = None
        self._wait = self.params.settle_frames
        self._samples = []

    def _settled(self, obs: Observation) -> bool:
        """True once the probed joints have stood still for ``settle_frames`` frames."""
        p = self.params
        qall = np.array([obs.robot.positions.get(j, 0.0) for j in p.joints])
        moved = self._q_prev is not None and float(np.max(np.abs(qall - self._q_prev))) > 5e-5
        self._q_prev = qall
        if moved:
            self._wait = p.settle_frames
            self._samples = []
            return False
        if self._wait > 0:
            self._wait -= 1
            return False
        return True

    def _at_rest(self, obs: Observation) -> Outcome | None:
        m = self._measure(obs)
        if m is None:
            return None
        joint = self.params.joints[self._joint_i]
        q = obs.robot.positions[joint]
        self._m0, self._q0[joint] = m, q
        self._move(joint, q, q + self._dist)
        self._q_prev = None
        self.enter(ProbePhase.MOVED)
        self._wait = self.params.settle_frames
        return None

    def _moved(self, obs: Observation) -> Outcome | None:
        p = self.params
        m = self._measure(obs)
        if m is None:
            return None
        assert self._m0 is not None
        joint = p.joints[self._joint_i]
        q = obs.robot.positions[joint]
        dq = q - self._q0[joint]
        dm = m - self._m0
        if p.return_to_start:
            self._move(joint, q, self._q0[joint])
        self._q_prev = None
        if np.hypot(*dm) < p.min_motion_px or abs(dq) < 1e-4:
            if self._dist * 2 > p.max_distance + 1e-12:
                return fail(
                    Reason.JACOBIAN,
                    f"moving {joint} by {dq * 1000:.1f} mm moved the contact only "
                    f"{np.hypot(*dm):.1f} px; cannot estimate the image Jacobian",
                )
            self._dist *= 2
        else:
            self._cols.append(dm / dq)
            self._dqs.append(dq)
            self._joint_i += 1
            self._dist = p.distance
            if self._joint_i == len(p.joints):
                return self._solved()
        self.enter(ProbePhase.AT_REST)
        self._wait = p.settle_frames
        return None

    def _solved(self) -> Outcome:
        p = self.params
        try:
            self.jacobian = ImageJacobian(np.stack(self._cols, axis=1), p.joints)
        except InvalidInputError as exc:
            return fail(Reason.JACOBIAN, f"probed Jacobian unusable: {exc}")
        return succeed(f"image Jacobian (px/m) {np.round(self.jacobian.J, 1).tolist()}")

    def _metrics(self) -> dict[str, Metric]:
        m: dict[str, Metric] = {}
        if self.jacobian is not None:
            for (i, j), v in np.ndenumerate(self.jacobian.J):
                m[f"J{i}{j}"] = float(v)
        for k, dq in enumerate(self._dqs):
            m[f"probe_{k}_m"] = dq
        return m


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

    def __init__(
        self, params: TracePathParams | None = None, safety: Safety | None = None, **kw: Any
    ) -> None:
        if params is None and "waypoints" in kw:
            kw["waypoints"] = tuple(tuple(map(float, w)) for w in kw["waypoints"])
            if kw.get("jacobian") is not None and not isinstance(kw["jacobian"], str):
                kw["jacobian"] = tuple(tuple(map(float, r)) for r in kw["jacobian"])
        super().__init__(params, safety, **kw)
        if safety is None:
            self.safety = Safety(max_force=self.params.max_force, timeout=self.params.timeout)
        self.jacobian: ImageJacobian | None = None

    def _begin(self) -> None:
        p = self.params
        self.enter(TracePhase.CONTACT)
        self._touch: MakeContact | None = None
        self._probe: ProbeJacobian | None = None
        self._path_px: FloatArray | None = None
        self._path_len = 0.0
        self._t_trace: float | None = None
        self._watch = ContactWatch(p.contact_lost_time)
        self._q_ref: FloatArray | None = None
        self._q0: FloatArray | None = None
        self._T0: FloatArray | None = None
        self._prev_q: FloatArray | None = None
        self._prev_m: FloatArray | None = None
        self._speed_px = 0.0
        self._meas: list[tuple[float, float]] = []
        self._gt: list[tuple[float, float]] = []
        self._lag: list[float] = []
        self._homography: FloatArray | None = None
        self._t_end: float | None = None
        self._seg_q: list[FloatArray] | None = None
        self._seg_i = 0
        self._seg_sent = False
        self.regulator = ForceRegulator(self, p.force_params, p.force_tolerance)
        if p.jacobian is not None and not isinstance(p.jacobian, str):
            self.jacobian = ImageJacobian(np.asarray(p.jacobian, dtype=np.float64))

    def phase_handlers(self) -> Mapping[str, PhaseHandler]:
        """Each :class:`TracePhase`'s control step."""
        return {
            TracePhase.CONTACT: self._contact,
            TracePhase.PROBE: self._probed,
            TracePhase.START: self._start_trace,
            TracePhase.TRACE: self._trace,
        }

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

    def _step(self, obs: Observation) -> Outcome | None:
        return self.step_phase(obs)

    def _contact(self, obs: Observation) -> Outcome | None:
        """Make contact at the force (a MakeContact child unless already pressing at it)."""
        p = self.params
        if self._touch is None:
            bad = self._absolute_off_view(obs)
            if bad is not None:
                return bad
            if obs.state.contact and abs(obs.state.force - p.force) <= p.force_tolerance:
                return self._in_contact(obs)
            self._touch = self.start_child(
                MakeContact(
                    target_force=p.force,
                    tolerance=p.force_tolerance,
                    max_force=p.max_force,
                    settle_time=0.3,
                    force=p.force_params,
                    timeout=min(30.0, p.timeout),
                )
            )
        step = self.run_child(self._touch, obs)
        if not step.succeeded:
            return step.outcome
        touch = self._touch.regulator
        self.regulator.set_stiffness(touch.stiffness if touch is not None else None)
        return self._in_contact(obs)

    def _in_contact(self, obs: Observation) -> Outcome | None:
        """Take the Jacobian given, or the kinematic one, or start probing for it."""
        p = self.params
        if p.jacobian == "kinematic":
            self.jacobian = kinematic_at_contact(obs, p.point, p.probe.joints)
        if self.jacobian is not None:
            self.enter(TracePhase.START)
            return None
        self.enter(TracePhase.PROBE)
        known = self.regulator.known_params(p.force_params)
        self._probe = self.start_child(ProbeJacobian(dataclasses.replace(
            p.probe, point=p.point, force=p.force, force_params=known)))
        return None

    def _probed(self, obs: Observation) -> Outcome | None:
        assert self._probe is not None
        step = self.run_child(self._probe, obs)
        if not step.succeeded:
            return step.outcome
        self.jacobian = self._probe.jacobian
        self.enter(TracePhase.START)
        return None

    def _hold_force(self, obs: Observation) -> None:
        """Regulate the lift toward the tracing force (every frame of start and trace)."""
        self.regulator.step(obs, self.params.force)
        if self.ctx is not None:
            self.ctx.annotate(target_force=self.params.force)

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

    def _trace(self, obs: Observation) -> Outcome | None:
        p = self.params
        self._hold_force(obs)
        assert self._path_px is not None and self._q_ref is not None and self.jacobian is not None
        assert self._t_trace is not None and self._q0 is not None and self._T0 is not None
        s = (obs.t - self._t_trace) * self._speed_px
        T = point_along(self._path_px, s)
        T_next = point_along(self._path_px, s + self._speed_px * max(obs.dt, 1 / 30))
        M = servo_point(obs.state, p.point)
        if self._watch.lost(obs.t, obs.state.contact and M is not None):
            return fail(Reason.CONTACT_LOST, f"contact lost for {p.contact_lost_time} s")
        q = joint_positions(obs, self.params.probe.joints)
        if p.open_loop and p.open_loop_mode == "segments":
            return self._trace_segments(obs, q, M)
        if p.open_loop:
            self._q_ref = self._q0 + self.jacobian.pinv() @ (T_next - self._T0)
        elif M is not None:
            self._q_ref = self._servo(obs, q, M, T, T_next)
        for j, v in zip(p.probe.joints, self._q_ref, strict=True):
            self.command(j, float(v))  # type: ignore[arg-type]
        self._record(obs, M, T)
        return self._at_end(obs, s, M)

    def _servo(
        self, obs: Observation, q: FloatArray, M: tuple[float, float], T: FloatArray,
        T_next: FloatArray,
    ) -> FloatArray:
        """The closed loop's next joint reference: IBVS toward ``T`` with feed-forward."""
        p = self.params
        assert self.jacobian is not None and self._q_ref is not None
        if self._prev_q is not None and self._prev_m is not None and p.broyden_alpha > 0:
            dq, dm = q - self._prev_q, np.asarray(M) - self._prev_m
            if np.linalg.norm(dq) > 2e-3:
                self.jacobian.broyden(dq, dm, alpha=p.broyden_alpha, min_dq=2e-3)
                self._prev_q, self._prev_m = q, np.asarray(M)
        else:
            self._prev_q, self._prev_m = q, np.asarray(M)
        ibvs = IBVSController(self.jacobian, p.gain, p.max_speed, p.deadband_px)
        dq = ibvs.update(T, M, obs.dt if obs.dt > 0 else 1 / 30)
        if p.feedforward:
            dq = dq + self.jacobian.pinv() @ (T_next - T)
        lead = 0.01
        return np.asarray(np.clip(self._q_ref + dq, q - lead, q + lead), dtype=np.float64)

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
