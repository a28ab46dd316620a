"""The :class:`Skill` base class: lifecycle, safety guard, stop-on-every-exit, composition.

A skill is driven either by ``run(ctx)`` (blocks, returns a :class:`SkillResult`) or by
``start(ctx)`` then ``tick()`` until it stops returning ``Status.RUNNING`` (one camera frame per
tick, never blocking longer), with ``cancel()`` at any time (idempotent, safe when idle).

Composition, one contract for every skill: a skill with phases names them in an enum and maps
each to its control step in :meth:`Skill.phase_handlers`; ``_step`` calls :meth:`Skill.step_phase`
and a handler moves on with :meth:`Skill.enter`. A parent starts a child on the same context with
:meth:`Skill.start_child` and steps it on the parent's own observation with
:meth:`Skill.run_child`, which says whether the child is running, succeeded or failed (a
:class:`~vpec_skills.skills.compose.ChildStep` carrying its result), so one frame drives both.

Every way out of a running skill - success, failure, timeout, safety stop, cancel, an exception,
KeyboardInterrupt - stops the robot and restores the effort limits it found.
"""

from __future__ import annotations

import abc
import contextlib
import dataclasses
import enum
import math
import numbers
import traceback
import types
import typing
from collections.abc import Iterable, Mapping
from typing import Any, ClassVar, Generic, TypeVar

from vpec_skills.control import DEFAULT_PERIOD, ForceParams, ForceRegulator, frame_dt
from vpec_skills.errors import (
    CameraError,
    DriverFault,
    EffortLimitError,
    InvalidInputError,
    SafetyStop,
    VpecError,
)
from vpec_skills.skills.compose import HANDLES, ChildStep, PhaseHandler
from vpec_skills.skills.context import Observation, SkillContext
from vpec_skills.skills.result import Metric, Outcome, Reason, SkillResult, Status
from vpec_skills.skills.safety import CallWait, Safety, call_with_timeout, lift_effort_limit
from vpec_skills.types import Joint

P = TypeVar("P")
S = TypeVar("S", bound="Skill[Any]")


def coerce(value: Any, hint: Any) -> Any:
    """``value`` as a parameter typed ``hint`` holds it: a mapping for a dataclass builds it, a
    sequence for a tuple becomes a tuple (its items coerced too), a number for a float a float.

    Keyword parameters (from code, YAML or ``vpec run --param``) go through this once, in
    :class:`Skill`; anything else is left as it is, for the dataclass's own checks.
    """
    union = typing.get_origin(hint) in (typing.Union, types.UnionType)
    for h in typing.get_args(hint) if union else (hint,):
        if dataclasses.is_dataclass(h) and isinstance(h, type) and isinstance(value, Mapping):
            return build_params(h, dict(value))
        args = typing.get_args(h)
        if typing.get_origin(h) is tuple and isinstance(value, Iterable) and not isinstance(
                value, str | bytes | Mapping):
            items = list(value)
            if len(args) == 2 and args[1] is Ellipsis:
                return tuple(coerce(v, args[0]) for v in items)
            if len(args) == len(items):
                return tuple(coerce(v, a) for v, a in zip(items, args, strict=True))
        if h is float and isinstance(value, numbers.Real) and not isinstance(value, bool):
            return float(value)
    return value


def build_params(cls: type[Any], kwargs: dict[str, Any]) -> Any:
    """The dataclass ``cls`` from keyword parameters, each coerced to its field's type; an
    unknown name is a clear error listing the known ones."""
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(kwargs) - names
    if unknown:
        raise InvalidInputError(
            f"{cls.__name__} has no parameter(s) {sorted(unknown)}; parameters: {sorted(names)}"
        )
    hints = typing.get_type_hints(cls)
    return cls(**{k: coerce(v, hints.get(k, Any)) for k, v in kwargs.items()})


class Skill(abc.ABC, Generic[P]):
    """Base of every skill: lifecycle, safety guard, stop-on-every-exit and the result.

    Subclasses set ``name`` and ``Params`` (a frozen dataclass), implement ``_begin`` (first
    setup, may raise InvalidInputError) and ``_step(obs)`` (one control step; return None to
    keep running, or :func:`succeed` / :func:`fail`), and may add ``_metrics``. A skill in
    phases also returns its dispatch table from ``phase_handlers``; one with sub-skills runs
    them with ``start_child`` and ``run_child`` (see the module doc).
    """

    name: ClassVar[str] = "skill"
    Params: ClassVar[type]
    Phase: ClassVar[type[enum.StrEnum] | None] = None
    """The skill's phases, in order, where it has any; each member's step is the method
    marked :func:`~vpec_skills.skills.compose.handles` with it."""
    _phase_steps: ClassVar[dict[str, str]] = {}
    inline: ClassVar[bool] = False
    """An inline skill is a part of its parent (a :class:`~vpec_skills.skills.sequence.Sequence`
    is one): it moves the robot only through its own children, which set their effort limits
    and stop the robot on their way out, so it sets and sends neither itself; its children's
    results stand in its place in its parent's result, and its failures read as theirs."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Collect the phase steps marked with ``handles`` and check them against ``Phase``."""
        super().__init_subclass__(**kwargs)
        steps: dict[str, str] = {}
        for klass in reversed(cls.__mro__):
            for attr, fn in vars(klass).items():
                for phase in getattr(fn, HANDLES, ()):
                    owner = steps.get(phase)
                    if owner is not None and owner != attr and klass is cls:
                        raise TypeError(f"{cls.__name__}: phase {phase!r} has two steps, "
                                        f"{owner} and {attr}")
                    steps[phase] = attr
        if not steps:
            return
        if cls.Phase is None:
            raise TypeError(f"{cls.__name__} marks phase steps but declares no Phase enum")
        members = {str(m) for m in cls.Phase}
        unknown = sorted(set(steps) - members)
        if unknown:
            raise TypeError(f"{cls.__name__} has a step for {unknown}, not phases of "
                            f"{cls.Phase.__name__} ({sorted(members)})")
        missing = sorted(members - set(steps))
        if missing:
            raise TypeError(f"{cls.__name__}: no step for phase(s) {missing} of "
                            f"{cls.Phase.__name__}")
        cls._phase_steps = steps

    def __init__(self, params: P | None = None, safety: Safety | None = None, **kwargs: Any):
        if params is not None and kwargs:
            raise InvalidInputError("pass either a params dataclass or keyword parameters")
        if params is None:
            params = build_params(self.Params, kwargs)
        self.params: P = params
        self.safety = safety or self.default_safety()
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
        self._phase_t0 = 0.0
        self._handlers: dict[str, PhaseHandler] = {}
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
        self._phase_t0 = 0.0
        self._handlers = dict(self.phase_handlers())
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

    def start_child(self, child: S) -> S:
        """Start a sub-skill on the same context; step it with :meth:`run_child`."""
        assert self.ctx is not None
        self.children.append(child)
        child.start(self.ctx)
        return child

    def run_child(self, child: Skill[Any], obs: Observation) -> ChildStep:
        """Run one step of ``child`` (started with :meth:`start_child`) on this step's ``obs``.

        The answer says whether it is running, succeeded or failed; on failure its ``outcome``
        is what this skill's step returns to end with the child's status and reason.
        """
        status = child.advance(obs)
        if status is Status.RUNNING:
            return ChildStep(status)
        res = child.result
        assert res is not None
        if status is Status.SUCCEEDED:
            return ChildStep(status, res)
        message = res.message if child.inline else f"{child.name}: {res.message}"
        return ChildStep(status, res, Outcome(status, res.reason, message))

    def default_safety(self) -> Safety:
        """The guard used when none is given: override to derive it from the parameters
        (their ``max_force`` and ``timeout``, typically)."""
        return Safety()

    def phase_handlers(self) -> Mapping[str, PhaseHandler]:
        """The dispatch table of a skill in phases: phase (a StrEnum member) -> its step.

        Read once at each start. The default is the methods marked
        :func:`~vpec_skills.skills.compose.handles`; a skill without phases has an empty table.
        """
        return {phase: getattr(self, attr) for phase, attr in self._phase_steps.items()}

    def enter(self, phase: str) -> None:
        """Move to ``phase`` and restart the phase clock (:attr:`phase_time`)."""
        if self.Phase is not None and phase not in {str(m) for m in self.Phase}:
            raise ValueError(f"{self.name} has no phase {phase!r}")
        self.phase = str(phase)
        self._phase_t0 = self.elapsed

    @property
    def phase_time(self) -> float:
        """Frame time since the current phase was entered (s)."""
        return self.elapsed - self._phase_t0

    def step_phase(self, obs: Observation) -> Outcome | None:
        """Run the current phase's handler from :meth:`phase_handlers` on ``obs``."""
        handler = self._handlers.get(self.phase)
        if handler is None:
            raise RuntimeError(f"{self.name} has no handler for phase {self.phase!r}")
        return handler(obs)

    @property
    def period(self) -> float:
        """The context's nominal control period (s); 1/30 s before the skill starts."""
        return self.ctx.period if self.ctx is not None else DEFAULT_PERIOD

    def frame_dt(self, obs: Observation) -> float:
        """The time step (s) of ``obs``: its own, or the nominal :attr:`period` on a first
        frame, which has none."""
        return frame_dt(obs.dt, self.period)

    def force_hold(self, params: ForceParams, tolerance: float) -> ForceRegulator:
        """A force hold (:class:`~vpec_skills.control.ForceRegulator`) on this skill's lift,
        designed at the context's period, on its force sense and command latency."""
        ctx = self.ctx
        assert ctx is not None, "a force hold needs a started skill (call it from _begin)"
        return ForceRegulator(lambda z: self.command("lift", z), params, tolerance,
                              period=ctx.period, fusion=ctx.fusion, latency=lambda: ctx.latency)

    @property
    def elapsed(self) -> float:
        """Frame time since this skill's first frame (s)."""
        if self._t0 is None or self._t_last is None:
            return 0.0
        return self._t_last - self._t0

    @abc.abstractmethod
    def _begin(self) -> None:
        """Prepare (validate inputs, remember start positions); no frame has been read yet."""

    def _step(self, obs: Observation) -> Outcome | None:
        """One control step; the default runs the current phase's step (:meth:`step_phase`)."""
        return self.step_phase(obs)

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
        if self.inline:
            return
        drv = self.ctx.driver
        self._saved_limits = dict(drv.effort_limits())
        limits = dict(self.safety.effort_limits)
        if self.safety.lift_from_force and "lift" in limits:
            margin = self.safety.lift_effort_margin
            if margin is None:
                margin = drv.effort_margin
            limits["lift"] = lift_effort_limit(drv, self.safety.max_force, limits["lift"],
                                               margin)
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
            children=[r for c in self.children for r in c._results()],
        )

    def _results(self) -> list[SkillResult]:
        """What this skill adds to its parent's result: its own, or an inline one's children's."""
        if self._result is None:
            return []
        return list(self._result.children) if self.inline else [self._result]

    def _stop_robot(self) -> str | None:
        if self.ctx is None or self.inline:
            return None
        try:
            call_with_timeout("stop()", self.ctx.driver.stop, self.safety.call_timeout,
                              self._call_wait())
        except Exception as exc:
            return f"{type(exc).__name__}: {exc}"
        return None

    def _call_wait(self) -> CallWait | None:
        """The safety's :data:`CallWait`, else the driver's own
        (:meth:`~vpec_skills.interfaces.RobotDriver.wait_call`)."""
        if self.safety.call_wait is not None or self.ctx is None:
            return self.safety.call_wait
        return getattr(self.ctx.driver, "wait_call", None)

    def _travel_floor(self) -> float:
        """The lowest lift position allowed now: past first contact, no further than
        ``max_force`` on the softest spring the compliance calibration allows. The bound comes
        from the lift's position at first contact, not from the camera."""
        fusion = self.ctx.fusion if self.ctx is not None else None
        if fusion is None or not fusion.touching or fusion.first_contact_lift is None:
            return -math.inf
        return fusion.first_contact_lift - fusion.compliance.travel_bound(self.safety.max_force)

    def command(self, joint: Joint, value: float) -> None:
        """Move ``joint`` to ``value`` within the driver's limits."""
        assert self.ctx is not None
        drv = self.ctx.driver
        lo, hi = drv.joint_limits().get(joint, (-math.inf, math.inf))
        if joint == "lift":
            lo = max(lo, self._travel_floor())
        target = float(min(max(value, lo), hi))
        call_with_timeout(f"move_to({joint})", lambda: drv.move_to(joint, target),
                          self.safety.call_timeout, self._call_wait())
