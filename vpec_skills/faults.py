"""Fault injection: wrappers that make any camera, estimator or driver misbehave on schedule.

A fault is active over a window of *frame time* (the camera's clock, so the simulated world's
lock-step time or a real robot's), which makes a campaign reproducible. The wrappers implement
the same interfaces as what they wrap, so a skill cannot tell it is being tested.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

import numpy as np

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
CAMERA_FAULTS = ("drop", "freeze", "delay")
ESTIMATOR_FAULTS = ("nan", "empty", "bias", "spurious")
DRIVER_FAULTS = ("driver_raise", "driver_hang", "effort_trip")


@dataclass(frozen=True)
class FaultSpec:
    """One scheduled fault.

    Attributes:
        kind: what goes wrong (see :data:`FAULT_KINDS`).
        start: frame time (s) at which it begins.
        duration: how long it lasts (s); ``inf`` for the rest of the run.
        params: kind-specific settings: ``factor`` (bias), ``delay`` (s), ``timeout`` (s, how
            long a camera may deliver nothing before it reports an error), ``uv`` and
            ``pressure_pa`` and ``sigma_px`` (spurious), ``joint`` (effort_trip), ``hang_s``.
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

    def open(self) -> None:
        self.inner.open()

    def close(self) -> None:
        self.inner.close()

    def read(self) -> Frame:
        frame = self.inner.read()
        since = frame.timestamp
        while True:
            on = self.schedule.active(frame.timestamp)
            drop = next((f for f in on if f.kind == "drop"), None)
            if drop is None:
                break
            timeout = float(drop.params.get("timeout", 0.5))
            if frame.timestamp - since >= timeout:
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
    """Wraps an estimator: NaN, empty, biased or spurious pressure near a distractor."""

    def __init__(self, inner: PressureEstimator, faults: Sequence[FaultSpec]) -> None:
        self.inner = inner
        self.gripper = inner.gripper
        self.schedule = _Schedule(faults, ESTIMATOR_FAULTS)

    def open(self) -> None:
        self.inner.open()

    def close(self) -> None:
        self.inner.close()

    def estimate(self, frame: Frame) -> PressureImage:
        est = self.inner.estimate(frame)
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
                sigma = float(f.params.get("sigma_px", 6.0))
                vv, uu = np.indices(p.shape)
                blob = np.exp(-((uu - u) ** 2 + (vv - v) ** 2) / (2 * sigma**2))
                p += float(f.params.get("pressure_pa", 20_000.0)) * blob
        return PressureImage(p, est.homography, est.pixel_area, est.timestamp, est.camera)


class FaultyDriver(RobotDriver):
    """Wraps a driver: commands that raise, commands that hang, or an effort trip.

    ``clock`` gives the current frame time (default: the inner driver's state timestamp).
    A hang calls ``hang`` (default: blocks on the inner driver's ``wait_until_idle`` for
    ``hang_s``), so a skill's driver-call watchdog can be tested without the wall clock.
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

    def _check(self, what: str) -> None:
        for f in self.schedule.active(self._clock()):
            if f.kind == "driver_raise":
                raise DriverError(f"injected driver failure in {what}")
            if f.kind == "driver_hang":
                self.inner.wait_until_idle(float(f.params.get("hang_s", 10.0)))
                raise DriverError(f"driver call {what} hung (injected)")
            if f.kind == "effort_trip":
                joint = str(f.params.get("joint", "lift"))
                flags = frozenset({f"{joint}:effort_limit"})
                raise EffortLimitError(f"{joint} passed its effort limit (injected)", flags)

    def connect(self) -> None:
        self.inner.connect()

    def close(self) -> None:
        self.inner.close()

    def state(self) -> RobotState:
        st = self.inner.state()
        trips = [f for f in self.schedule.active(st.timestamp) if f.kind == "effort_trip"]
        if trips:
            flags = {f"{f.params.get('joint', 'lift')}:effort_limit" for f in trips}
            return RobotState(st.timestamp, st.positions, st.efforts, st.faults | flags, st.moving)
        return st

    def move_to(self, joint: Joint, value: float) -> None:
        self._check(f"move_to({joint})")
        self.inner.move_to(joint, value)

    def move_by(self, joint: Joint, delta: float) -> None:
        self._check(f"move_by({joint})")
        self.inner.move_by(joint, delta)

    def set_velocity(self, joint: Joint, velocity: float) -> None:
        self._check(f"set_velocity({joint})")
        self.inner.set_velocity(joint, velocity)

    def supports_velocity(self, joint: Joint) -> bool:
        return self.inner.supports_velocity(joint)

    def stop(self) -> None:
        self.stop_calls += 1
        self.inner.stop()

    def joint_limits(self) -> dict[str, tuple[float, float]]:
        return self.inner.joint_limits()

    def set_effort_limit(self, joint: Joint, fraction: float) -> None:
        self.inner.set_effort_limit(joint, fraction)

    def effort_limits(self) -> dict[str, float]:
        return self.inner.effort_limits()

    def wait_until_idle(self, timeout: float) -> bool:
        return self.inner.wait_until_idle(timeout)

    def __getattr__(self, name: str) -> Any:
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)
