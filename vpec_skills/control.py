"""Controllers: force on the lift (bang-bang as the paper, or a designed PI) and image-based
visual servoing with an estimated, online-refined image Jacobian.

Sign convention: force controllers return a lift displacement in metres, positive = up (less
force). IBVS returns joint displacements (m) for the joints it drives (base x, arm y by default).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from vpec_skills.errors import InvalidInputError
from vpec_skills.types import FloatArray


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
