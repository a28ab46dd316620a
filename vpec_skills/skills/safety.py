"""The guard every skill runs under: :class:`Safety`, lift limits and the driver-call watchdog.

:func:`call_with_timeout` runs a driver command on a daemon thread so a hung driver becomes a
``DriverError`` (and a stopped robot) instead of a skill that never returns. How long it waits
is a :data:`CallWait`: the wall clock by default, or one that knows when a call hung (the fault
wrapper's :meth:`~vpec_skills.faults.FaultyDriver.wait_call`), so that on a lock-step world a
call slow on a loaded machine is never taken for a hung one.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from vpec_skills.errors import DriverError, InvalidInputError
from vpec_skills.interfaces import RobotDriver

CallWait = Callable[[threading.Thread, threading.Event, float], bool]
"""Waits for a watched driver call running on a thread, whose event is set once it has
returned; True once it has, False when it counts as hung. The float is the limit
(:attr:`Safety.call_timeout`). It waits on the event, not by joining the thread: a join that a
Ctrl-C interrupts takes a live thread for a finished one."""


def wall_wait(thread: threading.Thread, returned: threading.Event, timeout: float) -> bool:
    """The default :data:`CallWait`: the call is hung if it has not returned within
    ``timeout`` wall-clock seconds."""
    return returned.wait(timeout)


LOCKSTEP_POLL_S = 0.1
"""How often :func:`lockstep_wait` wakes, so that a Ctrl-C reaches the waiting thread."""


def lockstep_wait(thread: threading.Thread, returned: threading.Event, timeout: float) -> bool:
    """A :data:`CallWait` for a lock-step simulation: the call is never hung by the world, so
    wait until it returns; ``timeout`` plays no part. A machine under load makes such a call
    slow, never hung."""
    while not returned.wait(LOCKSTEP_POLL_S):
        pass
    return True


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
        call_timeout: seconds a driver command or stop may take before it counts as hung
            (DRIVER_ERROR), on the wall clock where the driver's calls are judged by it; None
            calls the driver directly, without a watchdog thread.
        call_wait: how the watchdog waits for a call (:data:`CallWait`); None asks the
            driver (:meth:`~vpec_skills.interfaces.RobotDriver.wait_call`): the wall clock on a
            robot, until the call returns on a lock-step simulation, and until it returns or
            hangs on the fault wrapper (:meth:`vpec_skills.faults.FaultyDriver.wait_call`).
        lift_from_force: tighten the lift's effort limit so that its guarded contact trips at
            ``max_force`` N of press, where the driver tells the lift's full-scale effort
            (:meth:`RobotDriver.max_efforts`). The ceiling is otherwise enforced on the estimate
            only, so an estimate that reads low (bias, empty) could drive the gripper into the
            table until the looser limit trips (the paper's failure mode).
        lift_effort_margin: what the lift's effort carries besides the press (N): a Stretch
            reports commanded current, so the carriage's friction and the battery's drift add
            to it; the guarded contact trips at ``max_force`` plus this. None takes the
            driver's own figure (:attr:`RobotDriver.effort_margin`).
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
    call_wait: CallWait | None = field(default=None, compare=False)
    lift_from_force: bool = True
    lift_effort_margin: float | None = None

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


def lift_effort_limit(driver: RobotDriver, max_force: float, default: float = 0.8,
                      margin: float = 0.0) -> float:
    """The lift effort fraction that trips at ``max_force`` plus ``margin`` N of effort, never
    above ``default``.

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
    return float(min(default, max(0.02, (max_force + margin) / full - idle)))


def call_with_timeout(
    what: str, fn: Callable[[], Any], timeout: float | None, wait: CallWait | None = None
) -> Any:
    """Run a driver call; raise DriverError if it has not returned within ``timeout`` s.

    A hung call is left on its daemon thread (it cannot be killed); the caller goes on to stop
    the robot. ``wait`` decides when the call counts as hung (default :func:`wall_wait`:
    wall-clock, not frame time, since while a call hangs no frame arrives).
    """
    if timeout is None:
        return fn()
    box: dict[str, Any] = {}
    returned = threading.Event()
    wait = wait or wall_wait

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
        wait(worker, returned, timeout)
    except KeyboardInterrupt:
        wait(worker, returned, timeout)  # the command lands before the stop that Ctrl-C leads to
        raise
    if not returned.is_set():
        raise DriverError(f"driver call {what} did not return within {timeout:g} s (hung)")
    if "error" in box:
        raise box["error"]
    return box.get("value")
