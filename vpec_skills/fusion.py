"""The fused force sense: the camera says whether and where, the finger's mechanics how hard.

:class:`ForceFusion` turns the visual :class:`~vpec_skills.types.PressureState` and the robot's
proprioception into the force state skills use. Its extended Kalman filter (filterpy) holds the
lift height at which the fingertips touch (``contact height``), the scale of the unit's spring
against its calibration (:class:`~vpec_skills.compliance.Compliance`), the visual estimate's
bias at the present pose and the lift effort's offset; the force is the spring's output at the
lift's encoder position plus the bent finger's press,
``scale * stiffness * (contact height - lift) + grip coupling * grip load``. A soft finger whose
pressed tip is held by friction (or by an object) and closed on bends and pushes that tip down
at a constant lift; the gripper motor's effort tells how far. It reads:

* the visual force, with the estimator's ``force_std``, and its contact evidence;
* the lift's encoder position;
* the lift's effort, as a Stretch reports it: commanded current through the firmware's 2 Hz
  filter, carrying the carriage's friction, so trusted while the lift moves steadily down and
  little otherwise, and not read while the gripper closes on the tips (the friction takes up
  the press it adds, and the effort's offset is new after it);
* the gripper's aperture and effort: closing changes the fingertips' geometry and so the
  contact height and the spring, whose uncertainty grows with it; the effort's change while
  the gripper closes past its narrowest aperture since the touch (and ``grip_grace`` s after,
  the effort reading lagging), less the share the spring's own change of press explains
  (``Compliance.grip_press_effort``), is the grip load, and the unit's calibrated grip
  coupling (``Compliance.grip_coupling``) turns it into press. The coupling is held fixed:
  the camera's force is too far off at a pose to refine it, and a load that is small most of
  the time leaves it unobservable.

First contact is the first of: the visual contact, the effort rising past its free-motion
baseline, or the lift passing below a known surface by three of its standard deviations. The
contact height then starts from that frame's lift and force. The visual pressure image stays
the source of *where* (peaks, tracks, centre of pressure). ``sense`` selects ``fused``,
``mechanics`` (no visual force or contact) or ``vision`` (the visual state passed through).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from vpec_skills.compliance import Compliance
from vpec_skills.errors import InvalidInputError
from vpec_skills.types import PressureState, RobotState

SENSES = ("fused", "mechanics", "vision")
"""The force senses a skill can run on."""


def check_sense(sense: str) -> str:
    """``sense`` if it names one of :data:`SENSES`, else a clear error."""
    if sense not in SENSES:
        raise InvalidInputError(f"unknown sense {sense!r}; choose one of {', '.join(SENSES)}")
    return sense


@dataclass(frozen=True)
class FusionConfig:
    """Noise models and thresholds of :class:`ForceFusion` (SI units).

    Attributes:
        vision_std: the visual force's noise (N) where the estimator states none; where it
            does (``PressureState.force_std``), that is used.
        vision_bias_std: how far the visual force may stray at a pose (N), the bias's prior;
            at most ``vision_bias_factor`` times the estimator's own spread.
        vision_bias_factor: the bias's prior as a multiple of the estimator's stated spread (an
            exact estimator, the sim's oracle, is then trusted as such).
        vision_bias_walk: how fast that bias wanders (N per s of frame time).
        vision_gate: visual forces further than this many standard deviations from the
            prediction are skipped (the estimate reads nothing while the fingertips slide).
        effort_std_moving: how far the effort's force may be off at a touch felt on a steady
            descent (N): the baseline then holds the friction.
        effort_std_still: how far it may be off at a touch seen otherwise (N).
        effort_std: noise of one effort reading (N): its tick and the controller's ripple.
        friction_mean: the carriage's Coulomb friction the effort carries (N): a reversal of the
            lift shifts the effort's force by twice it, against the new motion; it is locked
            while the lift stands, so then the effort's changes are the press's changes.
        friction_std: the uncertainty of that friction (N).
        friction_travel: lift travel (m) over which that friction shifts fully.
        effort_drift: how fast the effort's offset drifts (N per s of frame time: battery).
        effort_lag: delay of the effort behind the force (s): the firmware's 2 Hz filter.
        effort_baseline_tau: how long (s) the descent must have been steady, past three
            effort lags, before its effort is a baseline.
        baseline_delay: the baseline is the median effort of samples at least this old (s),
            so the first rise of a touch does not lift the baseline with it.
        effort_on: effort rise over its baseline (N) that counts as a touch, on
            ``effort_frames`` frames in a row.
        effort_frames: frames in a row the effort rise must last.
        scale_std: prior spread of the spring's scale against its calibration (fraction).
        scale_walk: how fast the scale wanders (fraction per s of frame time).
        height_per_travel: contact height uncertainty gained per metre of arm or base travel.
        aperture_coupling: contact height uncertainty (m) gained per metre of aperture
            change, closing or opening while pressing.
        surface_std: standard deviation (m) of a surface height given from outside (a camera
            calibration), used to catch a touch the other cues missed.
        release: lift this far (m) above the contact height ends the contact, unless the
            camera still sees it.
        release_travel: lift this far (m) above the first contact (or the contact height
            while the gripper stood still) ends it whatever the camera sees: a pinched object
            shows pressure in the air.
        memory_std: the least standard deviation (m) of a surface height remembered from a
            touch (the next touch is nearby, not at the same spot).
        memory_after: a contact must last this long (s) for its height to be remembered;
            after a release the camera must first see the contact end before its contact
            counts as a touch again (a pinched object shows pressure in the air).
        grip_closing_step: the aperture must fall this far (m) below its narrowest since the
            touch for the gripper to count as closing on the tips. A drag that pushes the
            fingers apart and the motor pulling them back is no close: the effort then holds
            the position, and the press it would predict is gone as soon as a tip slips.
        grip_grace: how long (s) after the last closing frame the effort's change still counts
            (the driver's effort reading lags the motion).
    """

    vision_std: float = 1.0
    vision_bias_std: float = 2.5
    vision_bias_factor: float = 2.5
    vision_bias_walk: float = 0.3
    vision_gate: float = 4.0
    effort_std_moving: float = 0.6
    effort_std_still: float = 4.0
    effort_std: float = 0.3
    friction_mean: float = 3.5
    friction_std: float = 1.0
    friction_travel: float = 0.0003
    effort_drift: float = 0.05
    effort_lag: float = 0.08
    effort_baseline_tau: float = 0.3
    baseline_delay: float = 0.25
    effort_on: float = 0.8
    effort_frames: int = 2
    scale_std: float = 0.08
    scale_walk: float = 0.01
    height_per_travel: float = 0.02
    aperture_coupling: float = 0.2
    surface_std: float = 0.004
    release: float = 0.0003
    release_travel: float = 0.002
    memory_std: float = 0.0015
    memory_after: float = 0.3
    grip_closing_step: float = 1e-4
    grip_grace: float = 0.3

    def __post_init__(self) -> None:
        for name in ("vision_std", "vision_bias_std", "effort_std_moving", "effort_std_still",
                     "effort_std", "friction_travel", "scale_std", "surface_std", "effort_on",
                     "memory_std"):
            if not getattr(self, name) > 0:
                raise InvalidInputError(f"{name} must be positive, got {getattr(self, name)}")
        if self.effort_frames < 1:
            raise InvalidInputError(f"effort_frames must be at least 1, got {self.effort_frames}")


class ForceFusion:
    """Fuses the visual force with lift travel and effort (see the module doc).

    Args:
        compliance: the gripper unit's spring.
        sense: ``fused``, ``mechanics`` or ``vision``.
        lift_full_effort: the lift's full-scale effort (N), to read its effort as a force;
            None leaves the effort out.
        config: noise models and thresholds.
        surface: the lift position (m) at which the fingertips meet the surface, where a
            calibration gives it (its spread is ``config.surface_std``).
    """

    def __init__(
        self,
        compliance: Compliance,
        sense: str = "fused",
        lift_full_effort: float | None = None,
        config: FusionConfig | None = None,
        surface: float | None = None,
    ) -> None:
        self.compliance = compliance
        self.sense = check_sense(sense)
        self.full = lift_full_effort
        self.config = config or FusionConfig()
        self.given_surface = surface
        self.reset()

    def forget_surface(self) -> None:
        """Forget the surface height remembered from the last touch (keep a given one): the
        fingertips were carried in the air to where that touch says nothing of the height, off
        an object one of them rested on, say. A remembered height there would count a touch
        in the air, above the table."""
        self.surface = self.given_surface
        self.surface_std = (self.config.surface_std if self.given_surface is not None
                            else math.inf)

    def reset(self) -> None:
        """Forget the contact, the baseline and the history (keeps what the surface is)."""
        cfg = self.config
        ekf = ExtendedKalmanFilter(dim_x=4, dim_z=1)
        ekf.x = np.array([[0.0], [1.0], [0.0], [0.0]])
        ekf.P = np.diag([1.0, cfg.scale_std**2, cfg.vision_bias_std**2,
                         cfg.effort_std_still**2])
        self._calm_height = 0.0
        self._last_vision_sd = cfg.vision_std
        self._reshaped = False
        self._touched_at = 0.0
        self._vision_armed = True
        self._fric_dir, self._fric_travel = -1.0, math.inf
        self._anchor: float | None = None
        self._ekf = ekf
        self.touching = False
        self.contact_height: float | None = None
        self.forget_surface()
        self._baseline: float | None = None
        self._rise = 0
        self._lifts: deque[tuple[float, float]] = deque(maxlen=64)
        self._efforts: deque[tuple[float, float]] = deque(maxlen=64)
        self._t: float | None = None
        self._pose: tuple[float, float, float] | None = None
        self._grip: float | None = None
        self._dgrip = 0.0
        self._load = 0.0
        self._closed_to = math.inf
        self._closing_until = -math.inf
        self._force = 0.0
        self._rate = 0.0
        self.force_std = 0.0
        self.first_contact_lift: float | None = None
        self.state: PressureState | None = None

    @property
    def bending(self) -> float:
        """The press (N) the finger's bending adds to the spring's now."""
        return self.compliance.grip_coupling * self._load if self.touching else 0.0

    @property
    def scale(self) -> float:
        """The spring's scale against the calibration, as refined so far."""
        return float(self._ekf.x[1, 0])

    def _lift_at(self, t: float) -> float:
        """The lift position at time ``t``, from the recent history (nearest older sample)."""
        best = self._lifts[-1][1]
        for ts, z in reversed(self._lifts):
            best = z
            if ts <= t + 1e-9:
                break
        return best

    def _effort_force(self, robot: RobotState) -> float | None:
        """The press the lift's effort tells, over its free-motion baseline (N)."""
        e = robot.efforts.get("lift")
        if e is None or self.full is None or self._baseline is None:
            return None
        return -(float(e) * self.full - self._baseline)

    def _steady_down(self, t: float, span_s: float) -> bool:
        """Whether the lift has come down at a steady speed over the last ``span_s`` s."""
        span = [z for ts, z in self._lifts if ts >= t - span_s - 1e-9]
        if len(span) < 4 or self._lifts[0][0] > t - span_s + 1e-9:
            return False
        steps = np.diff(np.array(span))
        mean = float(np.mean(steps))
        return bool(mean < -1e-6 and np.all(steps < 0)
                    and float(np.max(np.abs(steps - mean))) <= 0.5 * abs(mean))

    def update(self, visual: PressureState, robot: RobotState) -> PressureState:
        """Fold in one frame's visual state and the robot's state; returns the fused state."""
        if self.sense == "vision":
            self.state = visual
            return visual
        z = robot.positions.get("lift")
        if z is None or not math.isfinite(z):
            raise InvalidInputError("the fused force sense needs the lift's position; "
                                    "the driver reports none (use sense='vision')")
        t = visual.timestamp
        self._last_vision_sd = self._vision_sd(visual)
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        self._t = t
        self._lifts.append((t, float(z)))
        moved, dap = self._motion(robot)
        grip = robot.efforts.get("gripper")
        grip = float(grip) if grip is not None and math.isfinite(grip) else None
        self._dgrip = 0.0 if grip is None or self._grip is None else self._grip - grip
        self._grip = grip
        if not self.touching:
            self._free(visual, robot, t, float(z))
        elif self.first_contact_lift is not None:
            self._predict(t, dt, moved, dap, float(z))
            self._correct(visual, robot, t, float(z), dap)
        return self._output(visual, float(z), dt)

    def _motion(self, robot: RobotState) -> tuple[float, float]:
        """Arm and base travel, and the aperture change, since the last frame (m)."""
        p = robot.positions
        pose = (p.get("arm", 0.0), p.get("base", 0.0), p.get("gripper", 0.0))
        if self._pose is None:
            self._pose = pose
            return 0.0, 0.0
        moved = math.hypot(pose[0] - self._pose[0], pose[1] - self._pose[1])
        dap = abs(pose[2] - self._pose[2])
        self._pose = pose
        return moved, dap

    def _free(self, visual: PressureState, robot: RobotState, t: float, z: float) -> None:
        """No contact yet: keep the effort's baseline over a steady descent, look for a touch.

        The effort is read as a press only over a baseline taken while the lift comes down
        steadily (the friction and the drift are then in the baseline), and only while it
        still does so: starting, stopping or changing speed moves the effort by the
        carriage's friction, which is no touch.
        """
        cfg = self.config
        e = robot.efforts.get("lift")
        settle = 3.0 * cfg.effort_lag + cfg.effort_baseline_tau
        steady = e is not None and self.full is not None and self._steady_down(t, settle)
        if not steady:
            self._drop_baseline()
        fe = self._effort_force(robot)
        seen = self.sense == "fused" and visual.contact and self._vision_armed
        if self.sense == "fused" and not visual.contact:
            self._vision_armed = True
        felt = False
        if fe is not None:
            self._rise = self._rise + 1 if fe > cfg.effort_on else 0
            felt = self._rise >= cfg.effort_frames
        below = (self.surface is not None and math.isfinite(self.surface_std)
                 and z < self.surface - 3.0 * max(self.surface_std, cfg.memory_std))
        if seen or felt or below:
            k = self.compliance.stiffness * self.scale
            if felt and fe is not None:
                f0, z0, std = fe, self._lift_at(t - cfg.effort_lag), cfg.effort_std_moving
            elif seen and math.isfinite(visual.raw_force):
                f0, z0, std = max(0.0, visual.raw_force), z, cfg.vision_std
            else:
                f0, z0, std = 0.0, z, cfg.effort_std_still
            known = felt and fe is not None
            if not known and e is not None and self.full is not None:
                self._baseline = float(e) * self.full + max(0.0, f0)
            self._touch(z0 + max(0.0, f0) / k, std / k, known)
            return
        if steady and e is not None and self.full is not None:
            self._efforts.append((t, float(e) * self.full))
            old = [f for ts, f in self._efforts if ts <= t - cfg.baseline_delay]
            if old:
                self._baseline = float(np.median(old[-12:]))

    def _drop_baseline(self) -> None:
        """Forget the effort's free-motion baseline (the lift is no longer coming down
        steadily, or the contact ended)."""
        self._baseline, self._rise = None, 0
        self._efforts.clear()

    def _touch(self, height: float, std: float, effort_known: bool) -> None:
        """Start a contact at ``height`` (m, standard deviation ``std``)."""
        cfg = self.config
        ekf = self._ekf
        scale_var = float(ekf.P[1, 1]) if self.contact_height is not None else cfg.scale_std**2
        effort_sd = cfg.effort_std_moving if effort_known else cfg.effort_std_still
        ekf.x = np.array([[height], [float(ekf.x[1, 0])], [0.0], [0.0]])
        ekf.P = np.diag([std**2, scale_var, self._bias_std**2, effort_sd**2])
        self._load = 0.0
        self._closed_to = math.inf if self._pose is None else self._pose[2]
        self._closing_until = -math.inf
        self.touching = True
        self.contact_height = height
        self._calm_height = height
        self._reshaped = False
        self._touched_at = self._lifts[-1][0]
        self.first_contact_lift = self._lifts[-1][1]
        self._anchor, self._fric_dir, self._fric_travel = None, -1.0, math.inf

    def _vision_sd(self, visual: PressureState) -> float:
        """The visual force's noise (N): the estimator's own where stated."""
        sd = visual.force_std
        return float(sd) if math.isfinite(sd) and sd > 0 else self.config.vision_std

    @property
    def _bias_std(self) -> float:
        cfg = self.config
        return min(cfg.vision_bias_std, cfg.vision_bias_factor * self._last_vision_sd)

    def _friction_shift(self, lift: float) -> float:
        """How much (fraction) of the carriage's friction the lift's move to ``lift`` (m) may
        shift. A move within ``friction_travel`` of where the lift last turned shifts none (a
        dithering lift leaves it where it is); past that, a reversal shifts it over
        ``friction_travel``, after which it stays saturated in the new direction."""
        band = self.config.friction_travel
        if self._anchor is None:
            self._anchor = lift
            return 0.0
        d = lift - self._anchor
        if abs(d) <= band:
            return 0.0
        direction = 1.0 if d > 0 else -1.0
        excess = abs(d) - band
        self._anchor = lift - direction * band
        if direction != self._fric_dir:
            self._fric_dir, self._fric_travel = direction, 0.0
        fresh = max(0.0, min(excess, band - self._fric_travel))
        self._fric_travel += excess
        return fresh / band

    def _predict(self, t: float, dt: float, moved: float, dap: float, lift: float) -> None:
        cfg = self.config
        dz = lift - self._lifts[-2][1] if len(self._lifts) > 1 else 0.0
        shift = self._friction_shift(lift)
        # friction opposes the motion: turning up, the motor commands less for the same press
        self._ekf.x[3, 0] -= self._fric_dir * 2.0 * cfg.friction_mean * shift
        comp = self.compliance
        spring = -float(self._ekf.x[1, 0]) * comp.stiffness * dz
        ap = math.inf if self._pose is None else self._pose[2]
        if ap < self._closed_to - cfg.grip_closing_step:
            self._closed_to, self._closing_until = ap, t + cfg.grip_grace
        closing = t <= self._closing_until
        if closing:
            self._load += self._dgrip - comp.grip_press_effort * spring
        q = np.diag([
            (cfg.height_per_travel * moved) ** 2 + (cfg.aperture_coupling * dap) ** 2,
            cfg.scale_walk**2 * dt,
            cfg.vision_bias_walk**2 * dt,
            cfg.effort_drift**2 * dt + (2.0 * cfg.friction_std * shift) ** 2,
        ])
        self._ekf.P = self._ekf.P + q
        if closing:
            # the carriage's friction takes up an unknown share of the press a close adds at a
            # standing lift, so the effort's offset is new after it
            p = self._ekf.P
            p[3, :] = p[:, 3] = 0.0
            p[3, 3] = (2.0 * cfg.friction_mean) ** 2

    def _measure(self, f: float, lift: float, std: float, bias: int, gate: float) -> None:
        """One force reading ``f`` (N) of the spring at ``lift``, plus bias state ``bias``."""
        k0 = self.compliance.stiffness
        bent = self.bending

        def hjac(state: np.ndarray) -> np.ndarray:
            d = float(state[0, 0]) - lift
            h = np.array([[float(state[1, 0]) * k0, k0 * d, 0.0, 0.0]])
            h[0, bias] = 1.0
            return h

        def hx(state: np.ndarray) -> np.ndarray:
            d = float(state[0, 0]) - lift
            return np.array([[float(state[1, 0]) * k0 * d + bent + float(state[bias, 0])]])

        x = self._ekf.x
        h = hjac(x)
        s = float((h @ self._ekf.P @ h.T)[0, 0]) + std**2
        if abs(f - float(hx(x)[0, 0])) > gate * math.sqrt(s):
            return
        self._ekf.update(np.array([[f]]), hjac, hx, R=np.array([[std**2]]))
        self._ekf.x[1, 0] = float(np.clip(self._ekf.x[1, 0], 0.5, 1.5))

    def _correct(self, visual: PressureState, robot: RobotState, t: float, z: float,
                 dap: float) -> None:
        cfg = self.config
        fe = self._effort_force(robot)
        if fe is not None and t > self._closing_until:
            self._measure(fe, self._lift_at(t - cfg.effort_lag), cfg.effort_std, 3, math.inf)
        if self.sense == "fused" and math.isfinite(visual.raw_force):
            self._measure(visual.raw_force, z, self._vision_sd(visual), 2, cfg.vision_gate)
        height = float(self._ekf.x[0, 0])
        self.contact_height = height
        if dap >= 1e-4:
            self._reshaped = True
        if not self._reshaped:
            self._calm_height = height
        seen = self.sense == "fused" and visual.contact
        above = self.first_contact_lift is not None and z > max(
            self.first_contact_lift, self._calm_height) + cfg.release_travel
        if above or (z > height + cfg.release and not seen):
            self.touching = False
            self._drop_baseline()
            self._vision_armed = not seen
            if self._lifts[-1][0] - self._touched_at >= cfg.memory_after:
                self.surface = self._calm_height
                self.surface_std = max(cfg.memory_std, math.sqrt(float(self._ekf.P[0, 0])))

    def _output(self, visual: PressureState, z: float, dt: float) -> PressureState:
        x, p = self._ekf.x, self._ekf.P
        k0 = self.compliance.stiffness
        if self.touching:
            d = float(x[0, 0]) - z
            force = max(0.0, float(x[1, 0]) * k0 * d + self.bending)
            j = np.array([float(x[1, 0]) * k0, k0 * d, 0.0, 0.0])
            self.force_std = float(math.sqrt(max(0.0, float(j @ p @ j))))
        else:
            force, self.force_std = 0.0, 0.0
        if dt > 0:
            self._rate += ((force - self._force) / dt - self._rate) * 0.5
        self._force = force
        state = replace(visual, force=force, force_rate=self._rate, raw_force=force,
                        contact=self.touching, force_std=self.force_std, sense=self.sense)
        self.state = state
        return state
