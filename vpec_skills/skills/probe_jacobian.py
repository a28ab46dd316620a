"""ProbeJacobian: the short probing motion that estimates the image Jacobian of two joints.

Each joint in turn moves by a small distance while the lift holds the force; the servoed point's
image motion over the joint's motion is one column of the Jacobian. A sticking fingertip that
barely moves the point doubles the probe, up to ``max_distance``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from vpec_skills.control import ForceParams, ImageJacobian
from vpec_skills.errors import InvalidInputError
from vpec_skills.skills.compose import ContactWatch, handles
from vpec_skills.skills.context import Observation
from vpec_skills.skills.points import POINTS, servo_point
from vpec_skills.skills.result import Metric, Outcome, Reason, fail, succeed
from vpec_skills.skills.safety import Safety
from vpec_skills.skills.skill import Skill
from vpec_skills.types import FloatArray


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
    Phase = ProbePhase
    jacobian: ImageJacobian | None = None

    def default_safety(self) -> Safety:
        """The default guard with the probe's ``timeout``."""
        return Safety(timeout=self.params.timeout)

    def _begin(self) -> None:
        p = self.params
        if p.point not in POINTS:
            raise InvalidInputError(f"unknown point {p.point!r}; choose one of {POINTS}")
        if not 0 < p.distance <= p.max_distance:
            raise InvalidInputError("probe distance must be > 0 and <= max_distance")
        self.regulator = self.force_hold(p.force_params, tolerance=0.3)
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
        dt = self.frame_dt(obs)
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

    @handles(ProbePhase.AT_REST)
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

    @handles(ProbePhase.MOVED)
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
