"""Controllers: force on the lift (bang-bang as the paper, or a designed PI), the force hold
every pressing skill runs (:class:`ForceRegulator`), and image-based visual servoing with an
estimated, online-refined image Jacobian.

Sign convention: force controllers return a lift displacement in metres, positive = up (less
force). IBVS returns joint displacements (m) for the joints it drives (base x, arm y by default).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from vpec_skills.errors import InvalidInputError
from vpec_skills.fusion import ForceFusion
from vpec_skills.types import FloatArray, PressureState, RobotState

DEFAULT_PERIOD = 1.0 / 30.0
"""The control period (s) assumed where no one states it: a 30 fps camera's."""


def frame_dt(dt: float, period: float) -> float:
    """A frame's time step (s): its own ``dt``, or the nominal ``period`` on the first frame
    (which has no predecessor, so its ``dt`` is 0)."""
    return dt if dt > 0 else period


class ControlSample(Protocol):
    """What one control step hands the force hold: a skill's
    :class:`~vpec_skills.skills.context.Observation` is one."""

    @property
    def t(self) -> float:
        """Frame time (s)."""

    @property
    def dt(self) -> float:
        """Frame time since the previous frame (s); 0 on the first."""

    @property
    def state(self) -> PressureState:
        """The filtered (or fused) pressure state."""

    @property
    def robot(self) -> RobotState:
        """The robot's joints."""


class ForceController(Protocol):
    """Turns a force error into a lift displacement each control step."""

    def reset(self) -> None:
        """Forget internal state (integrators, previous errors)."""

    def update(self, target: float, force: float, dt: float) -> float:
        """Lift displacement (m, + = up) for this step."""


@dataclass
class BangBangController:
    """The paper's force controller: a fixed lift step toward the target outside a deadband.

    Two step sizes: ``coarse_step`` while the error exceeds ``coarse_band``, ``fine_step`` inside
    it, so a stiff contact does not limit-cycle across the deadband.

    Attributes:
        deadband: no motion while |target - force| <= deadband (N).
        fine_step: lift step (m) near the target.
        coarse_step: lift step (m) far from the target.
        coarse_band: error (N) beyond which the coarse step is used.
    """

    deadband: float = 0.1
    fine_step: float = 0.0005
    coarse_step: float = 0.002
    coarse_band: float = 1.0

    def __post_init__(self) -> None:
        if self.deadband < 0 or self.fine_step <= 0 or self.coarse_step <= 0:
            raise InvalidInputError("deadband must be >= 0 and the steps > 0")

    def reset(self) -> None:
        """Stateless; nothing to forget."""

    def update(self, target: float, force: float, dt: float) -> float:
        """+step (up) when pressing too hard, -step (down) when too light, 0 in the deadband."""
        err = target - force
        if abs(err) <= self.deadband:
            return 0.0
        step = self.coarse_step if abs(err) > self.coarse_band else self.fine_step
        return -step if err > 0 else step


@dataclass(frozen=True)
class ForcePlant:
    """Lift + compliance: force per metre of lift travel into the surface, with the lift's lag.

    G(s) = stiffness / (tau s + 1), plus ``delay_frames`` of estimation and control delay.
    """

    stiffness: float = 400.0
    tau: float = 0.1
    delay_frames: int = 1

    def transfer_function(self, dt: float) -> Any:
        """The discrete plant (python-control), zero-order hold at ``dt`` with the delay."""
        import control as ct

        g = ct.c2d(ct.tf([self.stiffness], [self.tau, 1.0]), dt, "zoh")
        if self.delay_frames > 0:
            g = g * ct.tf([1.0], [1.0] + [0.0] * self.delay_frames, dt)
        return g


@dataclass(frozen=True)
class PIGains:
    """PI gains (kp in m/N, ki in m/(N s)) and the sample time they were designed for."""

    kp: float
    ki: float
    dt: float


@dataclass(frozen=True)
class LoopCheck:
    """Margins and step response of the closed force loop (python-control)."""

    gain_margin: float
    phase_margin_deg: float
    crossover_hz: float
    overshoot_pct: float
    settling_time: float
    steady_state: float
    stable: bool


def pi_controller_tf(gains: PIGains) -> Any:
    """C(z) = kp + ki dt z / (z - 1) (backward-Euler integrator), as a python-control tf."""
    import control as ct

    dt = gains.dt
    return ct.tf([gains.kp + gains.ki * dt, -gains.kp], [1.0, -1.0], dt)


def check_force_loop(plant: ForcePlant, gains: PIGains) -> LoopCheck:
    """Gain/phase margins and unit-step response of the PI force loop on ``plant``."""
    import control as ct

    loop = pi_controller_tf(gains) * plant.transfer_function(gains.dt)
    gm, pm, _wcg, wcp = ct.margin(loop)
    closed = ct.feedback(loop, 1)
    poles = ct.poles(closed)
    stable = bool(np.all(np.abs(poles) < 1.0))
    t_end = max(3.0, 60 * gains.dt)
    t = np.arange(0.0, t_end, gains.dt)
    if stable:
        info = ct.step_info(closed, T=t)
        over, settle = float(info["Overshoot"]), float(info["SettlingTime"])
        ss = float(ct.dcgain(closed))
    else:
        over, settle, ss = math.inf, math.inf, math.nan
    return LoopCheck(
        gain_margin=float(gm),
        phase_margin_deg=float(pm),
        crossover_hz=float(wcp) / (2 * math.pi) if np.isfinite(wcp) else math.nan,
        overshoot_pct=over,
        settling_time=settle,
        steady_state=ss,
        stable=stable,
    )


def design_pi(
    plant: ForcePlant,
    dt: float,
    phase_margin_deg: float = 60.0,
    min_gain_margin_db: float = 10.0,
) -> tuple[PIGains, LoopCheck]:
    """PI gains for ``plant`` at sample time ``dt``, checked with python-control.

    The integral zero cancels the lift lag (ki / kp = 1 / tau), so the loop is an integrator
    with delay; the crossover is set from the wanted phase margin and the total delay (the frames
    of delay plus half a sample for the hold), then the gain is lowered until the discrete loop
    meets the phase and gain margins.
    """
    if dt <= 0 or plant.stiffness <= 0 or plant.tau < 0:
        raise InvalidInputError("dt and stiffness must be positive, tau non-negative")
    delay = plant.delay_frames * dt + dt / 2 + 1e-9
    wc = math.radians(90.0 - phase_margin_deg) / delay
    kp = wc * max(plant.tau, dt) / plant.stiffness
    tau = max(plant.tau, dt)
    for _ in range(60):
        gains = PIGains(kp=kp, ki=kp / tau, dt=dt)
        chk = check_force_loop(plant, gains)
        gm_db = 20 * math.log10(chk.gain_margin) if chk.gain_margin > 0 else -math.inf
        if chk.stable and chk.phase_margin_deg >= phase_margin_deg - 1e-6 and (
            gm_db >= min_gain_margin_db or not np.isfinite(chk.gain_margin)
        ):
            return gains, chk
        kp *= 0.85
    raise InvalidInputError(
        f"no PI gains meet a {phase_margin_deg} deg phase margin on this plant ({plant})"
    )


@dataclass
class PIController:
    """Velocity-form PI on the lift: du = kp (e - e_prev) + ki dt e; output = -du (down = +e).

    Attributes:
        gains: from :func:`design_pi`.
        max_step: largest lift displacement per step (m), anti-windup by construction of the
            velocity form (the integrator lives in the lift position).
    """

    gains: PIGains
    max_step: float = 0.003

    def __post_init__(self) -> None:
        self._prev: float | None = None

    def reset(self) -> None:
        """Forget the previous error."""
        self._prev = None

    def update(self, target: float, force: float, dt: float) -> float:
        """Lift displacement (m, + = up)."""
        e = target - force
        prev = e if self._prev is None else self._prev
        self._prev = e
        du = self.gains.kp * (e - prev) + self.gains.ki * max(dt, 0.0) * e
        return -float(np.clip(du, -self.max_step, self.max_step))


class ImageJacobian:
    """Image motion (px) per joint motion (m): m_dot = J q_dot, J of shape (2, n).

    Estimated from probing motions (least squares) and refined online with a damped Broyden
    update, clamped so noisy stick-slip observations cannot make it singular or flip.
    """

    def __init__(self, J: npt.ArrayLike, joints: tuple[str, ...] = ("base", "arm")) -> None:
        arr = np.asarray(J, dtype=np.float64)
        if arr.shape != (2, len(joints)):
            raise InvalidInputError(f"J must have shape (2, {len(joints)}), got {arr.shape}")
        if not np.all(np.isfinite(arr)) or np.linalg.matrix_rank(arr) < min(arr.shape):
            raise InvalidInputError(f"image Jacobian must be finite and full rank, got {arr}")
        self.J = arr
        self.J0 = arr.copy()
        self.joints = joints
        self.updates = 0

    @classmethod
    def from_probes(
        cls, dq: npt.ArrayLike, dm: npt.ArrayLike, joints: tuple[str, ...] = ("base", "arm")
    ) -> ImageJacobian:
        """Least-squares J from probe joint displacements dq (k, n) and image motions dm (k, 2)."""
        Q = np.asarray(dq, dtype=np.float64).reshape(-1, len(joints))
        M = np.asarray(dm, dtype=np.float64).reshape(-1, 2)
        if len(Q) < len(joints) or len(Q) != len(M):
            raise InvalidInputError(
                f"need at least {len(joints)} probes with matching image motions, "
                f"got {len(Q)} and {len(M)}"
            )
        JT, *_ = np.linalg.lstsq(Q, M, rcond=None)
        return cls(JT.T, joints)

    def pinv(self) -> FloatArray:
        """The pseudo-inverse J^+ (n, 2)."""
        return np.asarray(np.linalg.pinv(self.J), dtype=np.float64)

    def broyden(
        self, dq: npt.ArrayLike, dm: npt.ArrayLike, alpha: float = 0.3, min_dq: float = 1e-3
    ) -> bool:
        """J += alpha (dm - J dq) dq^T / (dq^T dq); skipped for tiny moves; True if applied.

        The result is kept within a factor 3 of the probed Jacobian's singular values and must
        keep the sign of its determinant, else the update is rejected.
        """
        q = np.asarray(dq, dtype=np.float64).ravel()
        m = np.asarray(dm, dtype=np.float64).ravel()
        nq = float(q @ q)
        if nq < min_dq**2 or not np.all(np.isfinite(m)):
            return False
        Jn = self.J + alpha * np.outer(m - self.J @ q, q) / nq
        s0 = np.linalg.svd(self.J0, compute_uv=False)
        s1 = np.linalg.svd(Jn, compute_uv=False)
        if s1.min() < s0.min() / 3 or s1.max() > s0.max() * 3:
            return False
        if self.J.shape[0] == self.J.shape[1] and np.sign(np.linalg.det(Jn)) != np.sign(
            np.linalg.det(self.J0)
        ):
            return False
        self.J = Jn
        self.updates += 1
        return True


@dataclass
class IBVSController:
    """E = T - M(t); dq = lambda J^+ E dt, limited per joint; zero inside a pixel deadband.

    Attributes:
        jacobian: the image Jacobian in use (refined online by the skill).
        gain: lambda (1/s): the error shrinks by about ``gain`` per second of frame time.
        max_speed: largest joint speed (m/s).
        deadband_px: no motion while |E| <= this.
    """

    jacobian: ImageJacobian
    gain: float = 2.0
    max_speed: float = 0.02
    deadband_px: float = 1.0

    def error(self, target: npt.ArrayLike, measured: npt.ArrayLike) -> FloatArray:
        """E = T - M (px)."""
        return np.asarray(target, dtype=np.float64) - np.asarray(measured, dtype=np.float64)

    def update(self, target: npt.ArrayLike, measured: npt.ArrayLike, dt: float) -> FloatArray:
        """Joint displacements (m) for this step, in the order of ``jacobian.joints``."""
        E = self.error(target, measured)
        if float(np.hypot(*E)) <= self.deadband_px or dt <= 0:
            return np.zeros(len(self.jacobian.joints))
        dq = self.gain * (self.jacobian.pinv() @ E) * dt
        lim = self.max_speed * dt
        scale = max(1.0, float(np.max(np.abs(dq))) / lim) if lim > 0 else 1.0
        return np.asarray(dq / scale, dtype=np.float64)


CONTROLLERS = ("bangbang", "pi")
FIT_LAGS = 3
"""Most frames of estimation delay the stiffness fit tries."""
FIT_DELAY = 0.1
"""Longest estimation delay (s) the fit tries: 3 frames at 30 Hz, 1 at 12 Hz (a longer one
at 12 Hz fits lags the loop does not have; docs/results.md, "Force control")."""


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


class IBVSServo:
    """One image-based visual servo step, shared by every skill that servoes an image point.

    Each step first refines the Jacobian from the joint and image motion since the last
    refinement (a damped Broyden update, once the joints have moved more than ``min_dq``), then
    moves the joint reference by the IBVS displacement (plus an optional feed-forward), no
    further than ``max_lead`` (m) from where the joints are, so a stuck joint does not wind up.

    Args:
        jacobian: the image Jacobian in use; refined in place.
        gain: IBVS lambda (1/s).
        max_speed: largest joint speed (m/s).
        deadband_px: no IBVS motion while the error is within this (px).
        broyden_alpha: online Jacobian update rate (0 disables it).
        max_lead: how far the joint reference may run ahead of the joints (m).
        min_dq: joint motion (m) that must accumulate before a Broyden update.
    """

    def __init__(
        self,
        jacobian: ImageJacobian,
        gain: float,
        max_speed: float,
        deadband_px: float,
        broyden_alpha: float = 0.1,
        max_lead: float = 0.01,
        min_dq: float = 2e-3,
    ) -> None:
        self.jacobian = jacobian
        self.ibvs = IBVSController(jacobian, gain, max_speed, deadband_px)
        self.broyden_alpha = broyden_alpha
        self.max_lead = max_lead
        self.min_dq = min_dq
        self._prev: tuple[FloatArray, FloatArray] | None = None

    def reset(self) -> None:
        """Forget the last refinement point (after the joints were moved some other way)."""
        self._prev = None

    def step(
        self,
        q: FloatArray,
        measured: npt.ArrayLike,
        target: npt.ArrayLike,
        q_ref: FloatArray,
        dt: float,
        feedforward_px: npt.ArrayLike | None = None,
    ) -> FloatArray:
        """The next joint reference (m) from the joints ``q``, the servoed point ``measured``
        and its ``target`` (px); ``feedforward_px`` is the target's own motion this step."""
        m = np.asarray(measured, dtype=np.float64)
        if self._prev is not None and self.broyden_alpha > 0:
            dq, dm = q - self._prev[0], m - self._prev[1]
            if np.linalg.norm(dq) > self.min_dq:
                self.jacobian.broyden(dq, dm, alpha=self.broyden_alpha, min_dq=self.min_dq)
                self._prev = (q, m)
        else:
            self._prev = (q, m)
        dq = self.ibvs.update(target, m, dt)
        if feedforward_px is not None:
            dq = dq + self.jacobian.pinv() @ np.asarray(feedforward_px, dtype=np.float64)
        lead = self.max_lead
        return np.asarray(np.clip(q_ref + dq, q - lead, q + lead), dtype=np.float64)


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
    """The force hold: drives the lift so the filtered force follows a target, estimating the
    contact's stiffness on the way.

    It sends each lift target through ``command`` (a skill's guarded ``command("lift", z)``)
    and designs its controller for the control ``period`` (s); ``fusion`` is the context's
    force sense (the stiffness then comes from its compliance) and ``latency`` reads the
    context's command latency (s) for the predictor.

    The lift target is kept here (not re-read from the robot each step), bounded to stay within
    ``max_lead`` of the measured lift, so a lagging or loaded lift neither winds up nor drifts.
    On a frame with no usable estimate (``raw_force`` is nan) the lift holds its reference: the
    filter's prediction is not a measurement to press on.
    """

    DEFAULT_STIFFNESS = 1000.0

    def __init__(
        self,
        command: Callable[[float], None],
        params: ForceParams,
        tolerance: float,
        period: float = DEFAULT_PERIOD,
        fusion: ForceFusion | None = None,
        latency: Callable[[], float] | None = None,
    ) -> None:
        if not period > 0:
            raise InvalidInputError(f"the control period must be positive, got {period} s")
        self.command = command
        self.period = float(period)
        self._fusion = fusion
        self._latency = latency
        self.p = params
        self.tolerance = tolerance
        self.deadband = params.deadband if params.deadband is not None else tolerance / 3.0
        self.stiffness = params.stiffness
        self._samples: list[tuple[tuple[float, ...], float]] = []
        self._lifts: deque[float] = deque(maxlen=FIT_LAGS + 1)
        self._sent: deque[tuple[float, float]] = deque()
        self.lift_ref: float | None = None
        self.controller: ForceController = self._make_controller()

    def _make_controller(self) -> ForceController:
        margin = self.p.stiffness_margin if self._fusion is None else 1.0
        k = self.DEFAULT_STIFFNESS if self.stiffness is None else self.stiffness * margin
        if self.p.controller == "pi":
            plant = ForcePlant(stiffness=k, tau=self.p.lift_tau, delay_frames=1)
            gains, _ = design_pi(plant, self.period)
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

    def observe_stiffness(self, obs: ControlSample) -> None:
        """Collect (lift, force) pairs in contact and fit the stiffness once they span enough.

        The estimate answers the lift a frame or more late (camera, network, filter), so each
        force is paired with the lift up to :data:`FIT_DELAY` before it and the lag whose
        pairs line up best (most negative correlation) gives the fit. Unlagged, the force that
        still rises after the lift has turned back up flattens it, and steps sized for the
        flattened fit limit-cycle (docs/skills.md, "MakeContact").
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
        lags = min(FIT_LAGS, max(1, round(FIT_DELAY / frame_dt(obs.dt, self.period))))
        k = fit_lagged_stiffness(self._samples, max_lag=lags)
        if k is not None:
            self.set_stiffness(k)

    def dead_time(self, obs: ControlSample) -> float:
        """Seconds from a command to the frame that shows its effect: the context's
        command latency, one frame, and the lift's response."""
        if self.p.dead_time is not None:
            return self.p.dead_time
        latency = self._latency() if self._latency is not None else 0.0
        return latency + frame_dt(obs.dt, self.period) + self.p.lift_tau

    def predicted_force(self, obs: ControlSample, lift: float) -> float:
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

    def raise_by(self, obs: ControlSample, dz: float) -> None:
        """Raise the lift target by ``dz`` (m) past where the hold put it (bounded as the hold
        is): a skill that knows the press is higher than the estimate says (sticking
        fingertips, :mod:`vpec_skills.skills.close_lift`) unloads through here, so the hold
        goes on from the new height instead of pulling back to the old one."""
        lift = obs.robot.positions.get("lift")
        if lift is None:
            raise InvalidInputError("the driver reports no lift position")
        ref = (self.lift_ref if self.lift_ref is not None else lift) + dz
        self.lift_ref = float(np.clip(ref, lift - self.p.max_lead, lift + self.p.max_lead))
        self.command(self.lift_ref)

    def step(self, obs: ControlSample, target: float, rise_only: bool = False) -> float:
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
            self.command(self.lift_ref)
            return 0.0
        delta = self.controller.update(target, self.predicted_force(obs, lift),
                                       frame_dt(obs.dt, self.period))
        if rise_only:
            delta = max(0.0, delta)
        ref = self.lift_ref + delta
        lead = self.p.max_lead
        before = self.lift_ref
        self.lift_ref = float(np.clip(ref, lift - lead, lift + lead))
        if self.lift_ref != before:
            self._sent.append((obs.t, self.lift_ref - before))
        self.command(self.lift_ref)
        return delta
