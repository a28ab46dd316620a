"""The skill API: lifecycle, results, the shared context and the safety guard.

A skill is driven either by ``run(ctx)`` (blocks, returns a :class:`SkillResult`) or by
``start(ctx)`` then ``tick()`` until it stops returning ``Status.RUNNING`` (one camera frame per
tick, never blocking longer), with ``cancel()`` at any time (idempotent, safe when idle). Skills
compose: a parent starts a child on the same :class:`SkillContext` and feeds it the parent's
observation through ``advance(obs)``, so one frame drives both.

Every way out of a running skill - success, failure, timeout, safety stop, cancel, an exception,
KeyboardInterrupt - stops the robot and restores the effort limits it found.
"""

from __future__ import annotations

import abc
import contextlib
import dataclasses
import enum
import math
import threading
import time
import traceback
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np

from vpec_skills.errors import (
    CameraError,
    DriverError,
    DriverFault,
    EffortLimitError,
    InvalidInputError,
    SafetyStop,
    VpecError,
)
from vpec_skills.filters import PressureFilter
from vpec_skills.interfaces import (
    Camera,
    GroundTruthSource,
    ObjectDetector,
    PressureEstimator,
    RobotDriver,
)
from vpec_skills.types import (
    FloatArray,
    Frame,
    GroundTruth,
    Joint,
    PressureImage,
    PressureState,
    RobotState,
)


class Status(enum.StrEnum):
    """Where a skill is in its life."""

    IDLE = "IDLE"
    RUNNING = "RUNNING"
    SUCCEEDED = "SUCCEEDED"
    FAILED = "FAILED"
    CANCELLED = "CANCELLED"

    @property
    def done(self) -> bool:
        """True for the three terminal states."""
        return self in (Status.SUCCEEDED, Status.FAILED, Status.CANCELLED)


class Reason(enum.StrEnum):
    """Why a skill ended (``OK`` on success)."""

    OK = "OK"
    NO_OBJECT = "NO_OBJECT"
    NO_CONTACT = "NO_CONTACT"
    CONTACT_LOST = "CONTACT_LOST"
    EFFORT_LIMIT = "EFFORT_LIMIT"
    FORCE_LIMIT = "FORCE_LIMIT"
    TIMEOUT = "TIMEOUT"
    DROPPED = "DROPPED"
    NOT_GRASPED = "NOT_GRASPED"
    STALE_ESTIMATE = "STALE_ESTIMATE"
    UNCONFIRMED = "UNCONFIRMED"
    DRIVER_ERROR = "DRIVER_ERROR"
    CAMERA_ERROR = "CAMERA_ERROR"
    JACOBIAN = "JACOBIAN"
    CANCELLED = "CANCELLED"
    INTERRUPTED = "INTERRUPTED"
    BAD_INPUT = "BAD_INPUT"
    INTERNAL_ERROR = "INTERNAL_ERROR"


Metric = float | int | str | bool | None


@dataclass
class SkillResult:
    """The outcome of one skill run.

    Attributes:
        skill: the skill's name.
        status: SUCCEEDED, FAILED or CANCELLED.
        reason: a :class:`Reason` code.
        message: a sentence for people.
        metrics: numbers the skill measured (errors, times, ground truth where known).
        trace: one telemetry row per frame the skill saw.
        duration: frame time from the first to the last frame (s).
        children: results of sub-skills, in order.
    """

    skill: str
    status: Status
    reason: Reason
    message: str
    metrics: dict[str, Metric] = field(default_factory=dict)
    trace: list[dict[str, Any]] = field(default_factory=list)
    duration: float = 0.0
    children: list[SkillResult] = field(default_factory=list)

    @property
    def succeeded(self) -> bool:
        """True when the skill reached its goal."""
        return self.status is Status.SUCCEEDED

    def to_dict(self, with_trace: bool = False) -> dict[str, Any]:
        """A JSON-ready dict (the trace only on request: it is long)."""
        d: dict[str, Any] = {
            "skill": self.skill,
            "status": str(self.status),
            "reason": str(self.reason),
            "message": self.message,
            "duration": self.duration,
            "metrics": dict(self.metrics),
            "children": [c.to_dict(with_trace=False) for c in self.children],
        }
        if with_trace:
            d["trace"] = self.trace
        return d


@dataclass(frozen=True)
class Safety:
    """The guard every skill runs under.

    Attributes:
        max_force: force ceiling (N) on the filtered or the raw estimate.
        timeout: frame-time budget of the skill (s).
        stale_after: frame time without a pressure measurement before stopping (s).
        max_frozen_frames: frames in a row whose timestamp does not advance before stopping.
        max_identical_frames: frames in a row whose image is byte-identical to the previous
            one, with the lift, arm or base moved more than :data:`MOVED_M` since the image
            last changed (a frozen camera repeating its last image under new timestamps),
            before stopping; a still robot may see identical images (a renderer does), so
            those do not count. None turns the check off (for test worlds that draw a static
            image).
        effort_limits: joint -> effort fraction set on the driver while the skill runs (never
            looser than a limit the driver already has).
        call_timeout: wall-clock seconds a driver command or stop may take before it counts as
            hung (DRIVER_ERROR); None calls the driver directly, without a watchdog thread.
        lift_from_force: tighten the lift's effort limit so that its guarded contact trips at
            ``max_force`` N of press, where the driver tells the lift's full-scale effort
            (:meth:`RobotDriver.max_efforts`). The ceiling is otherwise enforced on the estimate
            only, so an estimate that reads low (bias, empty) could drive the gripper into the
            table until the looser limit trips (the paper's failure mode).
    """

    max_force: float = 8.0
    timeout: float = 30.0
    stale_after: float = 0.5
    max_frozen_frames: int = 5
    effort_limits: dict[str, float] = field(
        default_factory=lambda: {"lift": 0.8, "arm": 0.8, "base": 0.8}
    )
    max_identical_frames: int | None = None
    call_timeout: float | None = 1.0
    lift_from_force: bool = True

    def __post_init__(self) -> None:
        if not (self.max_force > 0 and self.timeout > 0 and self.stale_after > 0):
            raise InvalidInputError("max_force, timeout and stale_after must be positive")
        if self.call_timeout is not None and not self.call_timeout > 0:
            raise InvalidInputError(f"call_timeout must be positive, got {self.call_timeout}")
        for j, f in self.effort_limits.items():
            if not 0 < f <= 1:
                raise InvalidInputError(f"effort limit for {j!r} must lie in (0, 1], got {f}")


def lift_full_effort(driver: RobotDriver) -> float | None:
    """The lift's full-scale effort (N) as the driver tells it (``max_efforts()``), else None."""
    try:
        full = float(driver.max_efforts().get("lift", math.nan))
    except Exception:
        return None
    return full if math.isfinite(full) and full > 0 else None


def lift_effort_limit(driver: RobotDriver, max_force: float, default: float = 0.8) -> float:
    """The lift effort fraction that trips at ``max_force`` N of press, never above ``default``.

    Uses the driver's full-scale lift effort (:func:`lift_full_effort`); without it,
    ``default``. Pressing down lowers the lift's effort from its idle (holding) value, so a
    positive idle effort is taken off the limit.
    """
    full = lift_full_effort(driver)
    if full is None:
        return default
    try:
        idle = max(0.0, float(driver.state().efforts.get("lift", 0.0)))
    except Exception:
        idle = 0.0
    return float(min(default, max(0.02, max_force / full - idle)))


@dataclass(frozen=True)
class Observation:
    """Everything one control step knows: the frame, its pressure, filtered state, robot, truth."""

    index: int
    t: float
    dt: float
    frame: Frame
    pressure: PressureImage | None
    state: PressureState
    robot: RobotState
    truth: GroundTruth | None
    frozen_frames: int = 0
    identical_frames: int = 0


Observer = Callable[[Observation, dict[str, Any]], None]


def call_with_timeout(what: str, fn: Callable[[], Any], timeout: float | None) -> Any:
    """Run a driver call; raise DriverError if it has not returned within ``timeout`` wall s.

    A hung call is left on its daemon thread (it cannot be killed); the caller goes on to stop
    the robot. Wall-clock, not frame time: while a call hangs no frame arrives.
    """
    if timeout is None:
        return fn()
    box: dict[str, Any] = {}
    returned = threading.Event()

    def target() -> None:
        try:
            box["value"] = fn()
        except BaseException as exc:
            box["error"] = exc
        finally:
            returned.set()

    worker = threading.Thread(target=target, name=f"vpec-call:{what}", daemon=True)
    worker.start()
    try:
        returned.wait(timeout)
    except KeyboardInterrupt:
        returned.wait(timeout)  # the command lands before the stop that Ctrl-C leads to
        raise
    if not returned.is_set():
        raise DriverError(f"driver call {what} did not return within {timeout:g} s (hung)")
    if "error" in box:
        raise box["error"]
    return box.get("value")


MOVED_M = 5e-4
"""Lift, arm or base travel (m) that must change the image: more while it stays identical
means the camera is frozen."""


def travel(before: dict[str, float] | None, now: dict[str, float]) -> float:
    """Largest lift, arm or base displacement (m) between two sets of joint positions."""
    if before is None:
        return 0.0
    return max(
        (abs(now[j] - before[j]) for j in ("lift", "arm", "base") if j in now and j in before),
        default=0.0,
    )


def joint_positions(obs: Observation, joints: Sequence[str]) -> FloatArray:
    """The positions of ``joints`` as a vector; a clear error if the driver lacks one."""
    try:
        return np.array([obs.robot.positions[j] for j in joints], dtype=np.float64)
    except KeyError as exc:
        raise InvalidInputError(f"the driver reports no {exc.args[0]!r} position") from None


def _unusable(pimg: PressureImage, frame: Frame) -> str | None:
    """Why an estimate cannot be used as a measurement (None if it can)."""
    w, h = frame.size
    if pimg.pressure.shape != (h, w):
        return f"estimate shape {pimg.pressure.shape} differs from the frame's {(h, w)}"
    if not np.isfinite(pimg.pressure).all():
        return "estimate contains NaN or infinite pressure"
    return None


class SkillContext:
    """What skills share: driver, camera, estimator, detector and the pressure filter.

    ``step()`` is the one control step: read a frame (advances the lock-step sim), estimate
    pressure (an estimator failure is a dropped frame: the filter predicts only), update the
    filter, read the robot and, where the driver offers it, ground truth. Telemetry rows go to
    ``trace``; observers (e.g. a video writer) see each row after the skill has filled it.
    """

    def __init__(
        self,
        driver: RobotDriver,
        camera: Camera,
        estimator: PressureEstimator,
        detector: ObjectDetector | None = None,
        filter: PressureFilter | None = None,
        ground_truth: bool = True,
    ) -> None:
        self.driver = driver
        self.camera = camera
        self.estimator = estimator
        self.detector = detector
        self.filter = filter or PressureFilter()
        self.truth_source: GroundTruthSource | None = (
            driver if ground_truth and isinstance(driver, GroundTruthSource) else None
        )
        self.trace: list[dict[str, Any]] = []
        self.observers: list[Observer] = []
        self.last: Observation | None = None
        self.estimator_errors = 0
        self.last_estimator_error: str | None = None
        self._index = 0
        self._frozen = 0
        self._digest: int | None = None
        self._identical = 0
        self._pose_at_change: dict[str, float] | None = None
        self._pending: dict[str, Any] | None = None
        self._step_wall = 0.0

    def step(self) -> Observation:
        """Run one control step and return its observation."""
        self._flush()
        frame = self.camera.read()
        wall0 = time.perf_counter()
        prev = self.last.t if self.last is not None else None
        t = frame.timestamp
        digest = zlib.crc32(np.ascontiguousarray(frame.image).data)
        same_image = digest == self._digest
        self._digest = digest
        if prev is not None and t <= prev:
            self._frozen += 1
            t = prev
        else:
            self._frozen = 0
        try:
            pimg: PressureImage | None = self.estimator.estimate(frame)
        except (KeyboardInterrupt, SystemExit):
            raise
        except Exception as exc:
            pimg = None
            self.estimator_errors += 1
            self.last_estimator_error = f"{type(exc).__name__}: {exc}"
        why = _unusable(pimg, frame) if pimg is not None else None
        if why is not None:
            pimg = None
            self.estimator_errors += 1
            self.last_estimator_error = why
        if self._frozen:
            pimg = None
        state = self.filter.update(pimg, t)
        self._step_wall = time.perf_counter() - wall0
        robot = self.driver.state()
        self._identical = self._identical + 1 if same_image else 0
        if not same_image or self._pose_at_change is None:
            self._pose_at_change = dict(robot.positions)
        moved = travel(self._pose_at_change, robot.positions) > MOVED_M
        truth = self.truth_source.ground_truth() if self.truth_source is not None else None
        obs = Observation(
            index=self._index,
            t=t,
            dt=0.0 if prev is None else t - prev,
            frame=frame,
            pressure=pimg,
            state=state,
            robot=robot,
            truth=truth,
            frozen_frames=self._frozen,
            identical_frames=self._identical if moved else 0,
        )
        self._index += 1
        self.last = obs
        self._pending = self._base_row(obs)
        self.trace.append(self._pending)
        return obs

    @property
    def latency(self) -> float:
        """Seconds from a frame's capture to the moment a command sent on it acts: the
        driver's own figure where it states one (the sim's honest clock), else the wall time
        the last step took to estimate and filter its frame."""
        lat = getattr(self.driver, "latency", None)
        if isinstance(lat, (int, float)) and math.isfinite(lat):
            return float(lat)
        return self._step_wall

    def annotate(self, **values: Any) -> None:
        """Add values (phase, targets, ...) to the telemetry row of the current step."""
        if self._pending is not None:
            self._pending.update(values)

    def flush(self) -> None:
        """Hand the current row to the observers (done automatically before the next step)."""
        self._flush()

    def _flush(self) -> None:
        if self._pending is not None and self.last is not None:
            row, self._pending = self._pending, None
            for ob in self.observers:
                ob(self.last, row)

    @staticmethod
    def _base_row(obs: Observation) -> dict[str, Any]:
        s, r = obs.state, obs.robot
        row: dict[str, Any] = {
            "t": obs.t,
            "force": s.force,
            "raw_force": None if math.isnan(s.raw_force) else s.raw_force,
            "force_rate": s.force_rate,
            "contact": s.contact,
            "peak_u": s.peak_max[0] if s.peak_max else None,
            "peak_v": s.peak_max[1] if s.peak_max else None,
        }
        tip = s.fingertip_mean
        row["tips_u"], row["tips_v"] = (tip if tip else (None, None))
        row["cop_u"], row["cop_v"] = (s.cop if s.cop else (None, None))
        for j in ("lift", "arm", "base", "gripper"):
            row[j] = r.positions.get(j)
        for j in ("lift", "arm", "base", "gripper"):
            row[f"{j}_effort"] = r.efforts.get(j)
        row["faults"] = ",".join(sorted(r.faults))
        if obs.truth is not None:
            row["gt_force"] = obs.truth.force
            cop = obs.truth.cop
            row["gt_cop_x"], row["gt_cop_y"] = (cop if cop else (None, None))
        return row


@dataclass(frozen=True)
class _Outcome:
    status: Status
    reason: Reason
    message: str


P = TypeVar("P")


def succeed(message: str) -> _Outcome:
    """What ``_step`` returns when the goal is reached."""
    return _Outcome(Status.SUCCEEDED, Reason.OK, message)


def fail(reason: Reason, message: str) -> _Outcome:
    """What ``_step`` returns on failure."""
    return _Outcome(Status.FAILED, reason, message)


class Skill(abc.ABC, Generic[P]):
    """Base of every skill: lifecycle, safety guard, stop-on-every-exit and the result.

    Subclasses set ``name`` and ``Params`` (a frozen dataclass), implement ``_begin`` (first
    setup, may raise InvalidInputError) and ``_step(obs)`` (one control step; return None to
    keep running, or :func:`succeed` / :func:`fail`), and may add ``_metrics``.
    """

    name: ClassVar[str] = "skill"
    Params: ClassVar[type]

    def __init__(self, params: P | None = None, safety: Safety | None = None, **kwargs: Any):
        if params is not None and kwargs:
            raise InvalidInputError("pass either a params dataclass or keyword parameters")
        if params is None:
            names = {f.name for f in dataclasses.fields(self.Params)}
            unknown = set(kwargs) - names
            if unknown:
                raise InvalidInputError(
                    f"{type(self).__name__} has no parameter(s) {sorted(unknown)}; "
                    f"parameters: {sorted(names)}"
                )
            params = self.Params(**kwargs)
        self.params: P = params
        self.safety = safety or Safety()
        self._status = Status.IDLE
        self._result: SkillResult | None = None
        self.ctx: SkillContext | None = None
        self._t0: float | None = None
        self._t_last: float | None = None
        self._row0 = 0
        self._saved_limits: dict[str, float] = {}
        self._in_tick = False
        self._cancel_requested = False
        self.children: list[Skill[Any]] = []
        self.phase = "idle"
        self.metrics: dict[str, Metric] = {}

    @property
    def status(self) -> Status:
        """The current status."""
        return self._status

    @property
    def result(self) -> SkillResult | None:
        """The result once the skill has finished, else None."""
        return self._result

    @property
    def feedback(self) -> str:
        """A short line on what it is doing (for a behaviour tree's feedback_message)."""
        return f"{self.name}: {self.phase}"

    def start(self, ctx: SkillContext) -> None:
        """Begin on ``ctx``: set effort limits and prepare; the first tick reads the first frame."""
        if self._status is Status.RUNNING:
            raise InvalidInputError(f"{self.name} is already running; cancel it first")
        self.ctx = ctx
        self._status = Status.RUNNING
        self._result = None
        self._t0 = self._t_last = None
        self._row0 = len(ctx.trace)
        self._cancel_requested = False
        self.children = []
        self.metrics = {}
        self.phase = "start"
        try:
            self._apply_limits()
            self._begin()
        except InvalidInputError as exc:
            self._finish(Status.FAILED, Reason.BAD_INPUT, str(exc))
        except DriverFault as exc:
            self._finish(Status.FAILED, self._fault_reason(exc), str(exc))

    def tick(self) -> Status:
        """One control step: read a frame, update, command. Returns the status after it."""
        if self._status is not Status.RUNNING or self.ctx is None:
            return self._status
        self._in_tick = True
        try:
            obs = self.ctx.step()
            self.advance(obs)
            self.ctx.flush()
        except CameraError as exc:
            self._finish(Status.FAILED, Reason.CAMERA_ERROR, f"camera failed: {exc}")
        except DriverFault as exc:
            self._finish(Status.FAILED, self._fault_reason(exc), str(exc))
        except VpecError as exc:
            self._finish(Status.FAILED, Reason.DRIVER_ERROR, f"{type(exc).__name__}: {exc}")
        except KeyboardInterrupt:
            self._finish(Status.CANCELLED, Reason.INTERRUPTED, "interrupted (Ctrl-C)")
            raise
        except Exception as exc:
            tb = traceback.format_exc(limit=3)
            self._finish(Status.FAILED, Reason.INTERNAL_ERROR, f"{type(exc).__name__}: {exc}\n{tb}")
        finally:
            self._in_tick = False
        if self._cancel_requested and self._status is Status.RUNNING:
            self._finish(Status.CANCELLED, Reason.CANCELLED, "cancelled")
        return self._status

    def advance(self, obs: Observation) -> Status:
        """Run this skill's control step on an observation someone else read (composition)."""
        if self._status is not Status.RUNNING:
            return self._status
        if self._t0 is None:
            self._t0 = obs.t
        self._t_last = obs.t
        try:
            self._guard(obs)
            out = self._step(obs)
            if self.ctx is not None:
                self.ctx.annotate(skill=self.name, phase=self.phase)
            if out is not None:
                self._finish(out.status, out.reason, out.message)
        except SafetyStop as exc:
            self._finish(Status.FAILED, Reason(exc.reason), str(exc))
        except DriverFault as exc:
            self._finish(Status.FAILED, self._fault_reason(exc), str(exc))
        except CameraError as exc:
            self._finish(Status.FAILED, Reason.CAMERA_ERROR, str(exc))
        except InvalidInputError as exc:
            self._finish(Status.FAILED, Reason.BAD_INPUT, str(exc))
        except KeyboardInterrupt:
            self._finish(Status.CANCELLED, Reason.INTERRUPTED, "interrupted (Ctrl-C)")
            raise
        except VpecError as exc:
            self._finish(Status.FAILED, Reason.DRIVER_ERROR, f"{type(exc).__name__}: {exc}")
        except Exception as exc:
            tb = traceback.format_exc(limit=3)
            self._finish(Status.FAILED, Reason.INTERNAL_ERROR, f"{type(exc).__name__}: {exc}\n{tb}")
        return self._status

    def cancel(self, reason: Reason = Reason.CANCELLED) -> None:
        """Stop now and end CANCELLED. Idempotent; does nothing when idle or finished.

        ``reason`` INTERRUPTED says a person or a signal (Ctrl-C, SIGTERM) stopped it.
        """
        if self._status is not Status.RUNNING:
            return
        if self._in_tick:
            self._cancel_requested = True
            return
        message = "interrupted" if reason is Reason.INTERRUPTED else "cancelled"
        self._finish(Status.CANCELLED, reason, message)

    def run(self, ctx: SkillContext) -> SkillResult:
        """Start and tick until done; always returns a result (re-raises KeyboardInterrupt)."""
        self.start(ctx)
        try:
            while self.tick() is Status.RUNNING:
                pass
        finally:
            if self._status is Status.RUNNING:
                self._finish(Status.CANCELLED, Reason.INTERRUPTED, "interrupted")
        assert self._result is not None
        return self._result

    def start_child(self, child: Skill[Any]) -> Skill[Any]:
        """Start a sub-skill on the same context; drive it with ``child.advance(obs)``."""
        assert self.ctx is not None
        self.children.append(child)
        child.start(self.ctx)
        return child

    @property
    def elapsed(self) -> float:
        """Frame time since this skill's first frame (s)."""
        if self._t0 is None or self._t_last is None:
            return 0.0
        return self._t_last - self._t0

    @abc.abstractmethod
    def _begin(self) -> None:
        """Prepare (validate inputs, remember start positions); no frame has been read yet."""

    @abc.abstractmethod
    def _step(self, obs: Observation) -> _Outcome | None:
        """One control step."""

    def _metrics(self) -> dict[str, Metric]:
        """Final metrics (default: whatever the skill put in ``self.metrics``)."""
        return dict(self.metrics)

    def _guard(self, obs: Observation) -> None:
        s = self.safety
        faults = obs.robot.faults
        if faults:
            effort = sorted(f for f in faults if "effort" in f)
            if effort:
                raise SafetyStop(Reason.EFFORT_LIMIT, f"effort limit tripped: {', '.join(effort)}")
            raise SafetyStop(Reason.DRIVER_ERROR, f"driver faults: {', '.join(sorted(faults))}")
        peak = max(obs.state.force, 0.0 if math.isnan(obs.state.raw_force) else obs.state.raw_force)
        if peak > s.max_force:
            raise SafetyStop(
                Reason.FORCE_LIMIT, f"force {peak:.2f} N passed the ceiling of {s.max_force:.2f} N"
            )
        if self.elapsed > s.timeout:
            raise SafetyStop(
                Reason.TIMEOUT, f"{self.name} took longer than {s.timeout:.1f} s of frame time"
            )
        if obs.frozen_frames >= s.max_frozen_frames:
            raise SafetyStop(
                Reason.STALE_ESTIMATE,
                f"frame timestamps stopped advancing for {obs.frozen_frames} frames",
            )
        if s.max_identical_frames is not None and obs.identical_frames >= s.max_identical_frames:
            raise SafetyStop(
                Reason.STALE_ESTIMATE,
                f"the camera repeated the same image for {obs.identical_frames} frames (frozen)",
            )
        if obs.state.frame_age > s.stale_after:
            extra = ""
            if self.ctx is not None and self.ctx.last_estimator_error:
                extra = f" (last estimator error: {self.ctx.last_estimator_error})"
            raise SafetyStop(
                Reason.STALE_ESTIMATE,
                f"no pressure estimate for {obs.state.frame_age:.2f} s{extra}",
            )

    @staticmethod
    def _fault_reason(exc: DriverFault) -> Reason:
        if isinstance(exc, EffortLimitError) or any("effort" in f for f in exc.flags):
            return Reason.EFFORT_LIMIT
        return Reason.DRIVER_ERROR

    def _apply_limits(self) -> None:
        assert self.ctx is not None
        drv = self.ctx.driver
        self._saved_limits = dict(drv.effort_limits())
        limits = dict(self.safety.effort_limits)
        if self.safety.lift_from_force and "lift" in limits:
            limits["lift"] = lift_effort_limit(drv, self.safety.max_force, limits["lift"])
        for joint, frac in limits.items():
            if joint in self._saved_limits:
                drv.set_effort_limit(joint, min(frac, self._saved_limits[joint]))  # type: ignore[arg-type]

    def _restore_limits(self) -> None:
        if self.ctx is None:
            return
        for joint, frac in self._saved_limits.items():
            with contextlib.suppress(Exception):
                self.ctx.driver.set_effort_limit(joint, frac)  # type: ignore[arg-type]

    def _finish(self, status: Status, reason: Reason, message: str) -> None:
        if self._status is not Status.RUNNING:
            return
        self._status = status
        for ch in self.children:
            if ch.status is Status.RUNNING:
                ch.cancel()
        stop_error = self._stop_robot()
        if stop_error and status is Status.SUCCEEDED:
            status, reason = Status.FAILED, Reason.DRIVER_ERROR
            message = f"{message}; but stopping the robot failed: {stop_error}"
            self._status = status
        self._restore_limits()
        try:
            metrics = self._metrics()
        except Exception as exc:
            metrics = {"metrics_error": f"{type(exc).__name__}: {exc}"}
        trace = self.ctx.trace[self._row0 :] if self.ctx is not None else []
        self.phase = str(status).lower()
        self._result = SkillResult(
            skill=self.name,
            status=status,
            reason=reason,
            message=message,
            metrics=metrics,
            trace=trace,
            duration=self.elapsed,
            children=[c.result for c in self.children if c.result is not None],
        )

    def _stop_robot(self) -> str | None:
        if self.ctx is None:
            return None
        try:
            call_with_timeout("stop()", self.ctx.driver.stop, self.safety.call_timeout)
        except Exception as exc:
            return f"{type(exc).__name__}: {exc}"
        return None

    def command(self, joint: Joint, value: float) -> None:
        """Move ``joint`` to ``value`` within the driver's limits."""
        assert self.ctx is not None
        drv = self.ctx.driver
        lo, hi = drv.joint_limits().get(joint, (-math.inf, math.inf))
        target = float(min(max(value, lo), hi))
        call_with_timeout(
            f"move_to({joint})", lambda: drv.move_to(joint, target), self.safety.call_timeout
        )
