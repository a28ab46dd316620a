"""Fault injection: wrappers that make any camera, estimator or driver misbehave on schedule.

A fault is active over a window of *frame time* (the camera's clock, so the simulated world's
lock-step time or a real robot's), which makes a campaign reproducible. The wrappers implement
the same interfaces as what they wrap, so a skill cannot tell it is being tested. They also
keep a small log (what was served when, stop commands, opens and closes) that the campaign in
:mod:`vpec_skills.experiments.faults` checks the invariants against.

Kinds: camera ``drop``, ``freeze``, ``delay``, ``interrupt`` (Ctrl-C inside a read); estimator
``nan``, ``empty`` (no pressure at all), ``bias`` (``factor``), ``spurious`` (a blob at ``uv``
pixels or ``xy`` surface metres, e.g. a distractor object); driver ``driver_raise``,
``driver_hang``, ``effort_trip``, ``base_slip`` (base moves ``scale`` more than commanded and
odometry does not see it); ``cancel`` is carried out by whoever drives the skill.
"""

from __future__ import annotations

import math
import threading
import zlib
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

import numpy as np

from vpec_skills.compliance import Compliance
from vpec_skills.errors import CameraError, DriverError, EffortLimitError, InvalidInputError
from vpec_skills.interfaces import Camera, PressureEstimator, RobotDriver
from vpec_skills.types import Frame, Joint, PressureImage, RobotState

FaultKind = Literal[
    "drop",
    "freeze",
    "delay",
    "nan",
    "empty",
    "bias",
    "spurious",
    "driver_raise",
    "driver_hang",
    "effort_trip",
    "cancel",
    "interrupt",
    "base_slip",
]
FAULT_KINDS: tuple[str, ...] = get_args(FaultKind)
WAIT_POLL_S = 0.005
"""How often :meth:`FaultyDriver.wait_call` looks whether its call entered a hang (s): only how
soon a hang is noticed, never whether."""
CAMERA_FAULTS = ("drop", "freeze", "delay", "interrupt")
ESTIMATOR_FAULTS = ("nan", "empty", "bias", "spurious")
DRIVER_FAULTS = ("driver_raise", "driver_hang", "effort_trip", "base_slip")


@dataclass(frozen=True)
class FaultSpec:
    """One scheduled fault.

    Attributes:
        kind: what goes wrong (see :data:`FAULT_KINDS`).
        start: frame time (s) at which it begins.
        duration: how long it lasts (s); ``inf`` for the rest of the run.
        params: kind-specific settings: ``factor`` (bias), ``delay`` (s), ``timeout`` (s, how
            long a camera may deliver nothing before it reports an error), ``uv`` or ``xy`` and
            ``pressure_pa`` and ``sigma_px`` (spurious), ``joint`` (effort_trip), ``hang_s`` and
            ``mode`` ("block": wall-clock, the world stands still; "sim": the world runs on)
            (driver_hang), ``scale`` (base_slip).
    """

    kind: str
    start: float
    duration: float = math.inf
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise InvalidInputError(
                f"unknown fault kind {self.kind!r}; kinds: {', '.join(FAULT_KINDS)}"
            )
        if not (math.isfinite(self.start) and self.start >= 0):
            raise InvalidInputError(f"fault start must be a time >= 0 s, got {self.start}")
        if not self.duration > 0:
            raise InvalidInputError(f"fault duration must be > 0 s, got {self.duration}")

    def active(self, t: float) -> bool:
        """Whether the fault is active at frame time ``t``."""
        return self.start <= t < self.start + self.duration

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FaultSpec:
        """Build from a scene-file entry such as ``{kind: bias, start: 2.0, factor: 0.5}``."""
        if "kind" not in d or "start" not in d:
            raise InvalidInputError(f"a fault needs 'kind' and 'start', got keys {sorted(d)}")
        params = {k: v for k, v in d.items() if k not in ("kind", "start", "duration")}
        return cls(str(d["kind"]), float(d["start"]), float(d.get("duration", math.inf)), params)


def parse_faults(entries: Iterable[Mapping[str, Any]] | None) -> list[FaultSpec]:
    """Parse a list of fault entries (from a scene file or a test)."""
    return [FaultSpec.from_dict(e) for e in (entries or [])]


class _Schedule:
    def __init__(self, faults: Sequence[FaultSpec], kinds: Sequence[str]) -> None:
        self.faults = [f for f in faults if f.kind in kinds]
        self.first_active: dict[str, float] = {}

    def active(self, t: float) -> list[FaultSpec]:
        on = [f for f in self.faults if f.active(t)]
        for f in on:
            self.first_active.setdefault(f.kind, t)
        return on


class FaultyCamera(Camera):
    """Wraps a camera: drops frames, freezes (repeats the last image) or delays them.

    A drop reads and discards frames (time goes on); if nothing is delivered for longer than
    ``timeout`` (default 0.5 s) the camera raises :class:`CameraError`, as a real one would.
    """

    def __init__(self, inner: Camera, faults: Sequence[FaultSpec]) -> None:
        self.inner = inner
        self.name = inner.name
        self.schedule = _Schedule(faults, CAMERA_FAULTS)
        self._last: Frame | None = None
        self._queue: deque[Frame] = deque()
        self.opens = 0
        self.closes = 0
        self.log: list[tuple[float, float, bool]] = []
        """One row per frame served: (true time, served timestamp, same image as before)."""
        self.gave_up_at: float | None = None
        self.interrupted_at: float | None = None
        self._digest: int | None = None

    def open(self) -> None:
        self.opens += 1
        self.inner.open()

    def close(self) -> None:
        self.closes += 1
        self.inner.close()

    def read(self) -> Frame:
        frame = self.inner.read()
        now = frame.timestamp
        out = self._serve(frame)
        digest = zlib.crc32(np.ascontiguousarray(out.image).data)
        self.log.append((now, out.timestamp, digest == self._digest))
        self._digest = digest
        if self.interrupted_at is None and any(
            f.kind == "interrupt" for f in self.schedule.active(now)
        ):
            self.interrupted_at = now
            raise KeyboardInterrupt
        return out

    def _serve(self, frame: Frame) -> Frame:
        since = frame.timestamp
        while True:
            on = self.schedule.active(frame.timestamp)
            drop = next((f for f in on if f.kind == "drop"), None)
            if drop is None:
                break
            timeout = float(drop.params.get("timeout", 0.5))
            if frame.timestamp - since >= timeout:
                self.gave_up_at = frame.timestamp
                raise CameraError(
                    f"camera {self.name!r} delivered no frame for {timeout:.2f} s (injected drop)"
                )
            frame = self.inner.read()
        on = self.schedule.active(frame.timestamp)
        if any(f.kind == "freeze" for f in on) and self._last is not None:
            out = Frame(
                self._last.image, frame.timestamp, frame.camera, frame.intrinsics, frame.homography
            )
        else:
            self._last = frame
            out = frame
        delay = next((f for f in on if f.kind == "delay"), None)
        self._queue.append(out)
        if delay is None:
            self._queue.clear()
            return out
        lag = float(delay.params.get("delay", 0.2))
        while len(self._queue) > 1 and self._queue[1].timestamp <= out.timestamp - lag:
            self._queue.popleft()
        old = self._queue[0]
        return Frame(old.image, old.timestamp, old.camera, old.intrinsics, old.homography)


class FaultyEstimator(PressureEstimator):
    """Wraps an estimator: NaN, empty, biased or spurious pressure near a distractor.

    An estimator is a function of its image, so the very same image object (a frozen camera)
    gets the previous estimate again, re-stamped; an estimator that ignores the image (the
    sim's oracle) thereby sees a freeze the way a network would.
    """

    def __init__(self, inner: PressureEstimator, faults: Sequence[FaultSpec]) -> None:
        self.inner = inner
        self.gripper = inner.gripper
        self.schedule = _Schedule(faults, ESTIMATOR_FAULTS)
        self.opens = 0
        self.closes = 0
        self.log: list[tuple[float, bool]] = []
        """One row per estimate: (frame timestamp, usable = finite pressure)."""
        self._prev: tuple[Any, PressureImage] | None = None

    def open(self) -> None:
        self.opens += 1
        self.inner.open()

    def close(self) -> None:
        self.closes += 1
        self.inner.close()

    def estimate(self, frame: Frame) -> PressureImage:
        if self._prev is not None and self._prev[0] is frame.image:
            old = self._prev[1]
            est = PressureImage(
                old.pressure, old.homography, old.pixel_area, frame.timestamp, old.camera
            )
        else:
            est = self._faulted(frame, self.inner.estimate(frame))
        self._prev = (frame.image, est)
        self.log.append((frame.timestamp, bool(np.isfinite(est.pressure).all())))
        return est

    def _faulted(self, frame: Frame, est: PressureImage) -> PressureImage:
        on = self.schedule.active(frame.timestamp)
        if not on:
            return est
        p = est.pressure.copy()
        for f in on:
            if f.kind == "nan":
                p[:] = np.nan
            elif f.kind == "empty":
                p[:] = 0.0
            elif f.kind == "bias":
                p *= float(f.params.get("factor", 2.0))
            elif f.kind == "spurious":
                u, v = f.params.get("uv", (p.shape[1] / 2, p.shape[0] / 2))
                if "xy" in f.params and frame.homography is not None:
                    q = frame.homography @ np.array([*map(float, f.params["xy"]), 1.0])
                    u, v = q[0] / q[2], q[1] / q[2]
                sigma = float(f.params.get("sigma_px", 6.0))
                vv, uu = np.indices(p.shape)
                blob = np.exp(-((uu - u) ** 2 + (vv - v) ** 2) / (2 * sigma**2))
                p += float(f.params.get("pressure_pa", 20_000.0)) * blob
        return PressureImage(p, est.homography, est.pixel_area, est.timestamp, est.camera)


class FaultyDriver(RobotDriver):
    """Wraps a driver: commands that raise or hang, an effort trip, bursts of base slip.

    ``clock`` gives the current frame time (default: the inner driver's state timestamp).
    A hang in ``mode`` "block" (default) blocks the calling thread on the wall clock for
    ``hang_s`` (or until :meth:`close`) while the lock-step world stands still, then raises; in
    "sim" it runs the inner driver's ``wait_until_idle`` for ``hang_s`` of world time (the
    robot carries on with its last command) before raising. Neither carries out the command.
    :meth:`wait_call` is a watchdog wait (:data:`~vpec_skills.skills.safety.CallWait`) that
    counts a call as hung when, and only when, it is blocked in such a hang.
    A base slip adds ``scale`` times each commanded base displacement to the real motion and
    hides it from odometry, as wheels slipping on carpet do.
    """

    def __init__(
        self,
        inner: RobotDriver,
        faults: Sequence[FaultSpec],
        clock: Callable[[], float] | None = None,
    ) -> None:
        self.inner = inner
        self.schedule = _Schedule(faults, DRIVER_FAULTS)
        self._clock = clock or (lambda: inner.state().timestamp)
        self.stop_calls = 0
        self.stop_times: list[float] = []
        self.opens = 0
        self.closes = 0
        self.fault_at: float | None = None
        """Frame time of the first injected raise, hang or effort trip a caller could see."""
        self.flag_seen_at: float | None = None
        """Frame time of the first state() that reported any fault flag."""
        self.slip = 0.0
        self.hanging = threading.Event()
        """Set once a call is blocked in an injected ("block") hang."""
        self._hung: set[threading.Thread] = set()
        self._release = threading.Event()

    def _note(self, t: float) -> None:
        if self.fault_at is None:
            self.fault_at = t

    def _check(self, what: str) -> None:
        t = self._clock()
        for f in self.schedule.active(t):
            if f.kind == "driver_raise":
                self._note(t)
                raise DriverError(f"injected driver failure in {what}")
            if f.kind == "driver_hang":
                self._note(t)
                hang = float(f.params.get("hang_s", 10.0))
                if f.params.get("mode", "block") == "sim":
                    self.inner.wait_until_idle(hang)
                else:
                    self._hung.add(threading.current_thread())
                    self.hanging.set()
                    self._release.wait(hang)
                raise DriverError(f"driver call {what} hung (injected)")
            if f.kind == "effort_trip":
                self._note(t)
                joint = str(f.params.get("joint", "lift"))
                flags = frozenset({f"{joint}:effort_limit"})
                raise EffortLimitError(f"{joint} passed its effort limit (injected)", flags)

    def wait_call(self, thread: threading.Thread, returned: threading.Event,
                  timeout: float) -> bool:
        """Wait for a watched call on ``thread``: True once it has returned (``returned`` is
        set), False as soon as it is blocked in an injected hang. ``timeout`` plays no part: on
        a lock-step world nothing else hangs, and a call slow on a loaded machine must not count
        as hung."""
        while not returned.wait(WAIT_POLL_S):
            if thread in self._hung:
                return returned.is_set()
        return True

    def _slip_scale(self) -> float:
        on = [f for f in self.schedule.active(self._clock()) if f.kind == "base_slip"]
        return sum(float(f.params.get("scale", 0.5)) for f in on)

    def connect(self) -> None:
        self.opens += 1
        self.inner.connect()

    def open(self) -> None:
        self.connect()

    def close(self) -> None:
        self.closes += 1
        self._release.set()
        self.inner.close()

    def state(self) -> RobotState:
        st = self.inner.state()
        trips = [f for f in self.schedule.active(st.timestamp) if f.kind == "effort_trip"]
        faults = st.faults | {f"{f.params.get('joint', 'lift')}:effort_limit" for f in trips}
        if trips:
            self._note(st.timestamp)
        if faults and self.flag_seen_at is None:
            self.flag_seen_at = st.timestamp
        pos = st.positions
        if self.slip and "base" in pos:
            pos = {**pos, "base": pos["base"] - self.slip}
        if faults == st.faults and pos is st.positions:
            return st
        return RobotState(st.timestamp, pos, st.efforts, frozenset(faults), st.moving)

    def _base_target(self, value: float) -> float:
        scale = self._slip_scale()
        if scale:
            seen = self.inner.state().positions.get("base", value) - self.slip
            self.slip += scale * (value - seen)
        return value + self.slip

    def move_to(self, joint: Joint, value: float) -> None:
        self._check(f"move_to({joint})")
        if joint == "base":
            value = self._base_target(value)
        self.inner.move_to(joint, value)

    def move_by(self, joint: Joint, delta: float) -> None:
        self._check(f"move_by({joint})")
        scale = self._slip_scale() if joint == "base" else 0.0
        self.slip += scale * delta
        self.inner.move_by(joint, delta * (1.0 + scale))

    def set_velocity(self, joint: Joint, velocity: float) -> None:
        self._check(f"set_velocity({joint})")
        self.inner.set_velocity(joint, velocity)

    def supports_velocity(self, joint: Joint) -> bool:
        return self.inner.supports_velocity(joint)

    def stop(self) -> None:
        self.stop_calls += 1
        try:
            self.stop_times.append(self._clock())
        except Exception:
            self.stop_times.append(math.nan)
        self.inner.stop()

    def joint_limits(self) -> dict[str, tuple[float, float]]:
        return self.inner.joint_limits()

    def set_effort_limit(self, joint: Joint, fraction: float) -> None:
        self.inner.set_effort_limit(joint, fraction)

    def effort_limits(self) -> dict[str, float]:
        return self.inner.effort_limits()

    def max_efforts(self) -> dict[str, float]:
        return self.inner.max_efforts()

    @property
    def effort_margin(self) -> float:  # type: ignore[override]
        return self.inner.effort_margin

    def compliance(self) -> Compliance | None:
        return self.inner.compliance()

    def surface_lift(self) -> float | None:
        return self.inner.surface_lift()

    def wait_until_idle(self, timeout: float) -> bool:
        return self.inner.wait_until_idle(timeout)

    def __getattr__(self, name: str) -> Any:
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)


def driver_faults(driver: object) -> list[FaultSpec]:
    """The faults a driver's own configuration asks for (a sim scene's ``faults:`` list).

    A driver offers them as a ``fault_specs`` attribute (a list of mappings); none is fine.
    """
    return parse_faults(getattr(driver, "fault_specs", None) or [])


def wrap_faults(
    driver: RobotDriver,
    camera: Camera,
    estimator: PressureEstimator,
    faults: Sequence[FaultSpec] = (),
    from_driver: bool = True,
) -> tuple[FaultyDriver, FaultyCamera, FaultyEstimator]:
    """Wrap a rig so ``faults`` (plus the driver's own, e.g. the scene file's) are injected.

    The camera's clock is the frame clock; the driver's clock is the wrapped driver's state.
    """
    specs = list(faults) + (driver_faults(driver) if from_driver else [])
    return (
        FaultyDriver(driver, specs),
        FaultyCamera(camera, specs),
        FaultyEstimator(estimator, specs),
    )
