"""Knobs and the call log of the fake stretch4_body (test-only; the real package has no such
module). Tests set these before ``RobotClient()`` is constructed and read ``HW.calls`` after.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class FakeServer:
    """What the RobotServer behind the fake client looks like."""

    running: bool = True
    startup_ok: bool = True
    homed: bool = True
    runstop: bool = False
    init_error: BaseException | None = None
    lift: float = 0.5
    arm: float = 0.1
    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    wrist_yaw: float = 0.0
    gripper_command: float = 0.0
    lift_effort_pct: float = 12.0
    arm_effort_pct: float = 0.0
    moving: bool = False
    guarded: str | None = None
    tool: str = "stretch_gripper"
    calls: list[tuple[str, tuple[Any, ...], dict[str, Any]]] = field(default_factory=list)
    pushed: list[list[tuple[str, tuple[Any, ...], dict[str, Any]]]] = field(default_factory=list)
    queued: list[tuple[str, tuple[Any, ...], dict[str, Any]]] = field(default_factory=list)

    def names(self) -> list[str]:
        """The ``client.method`` names of the recorded calls, in order."""
        return [c[0] for c in self.calls]

    def find(self, name: str) -> list[tuple[tuple[Any, ...], dict[str, Any]]]:
        """The (args, kwargs) of every call named ``name``."""
        return [(a, k) for n, a, k in self.calls if n == name]

    def status(self) -> dict[str, Any]:
        """The status dict the server publishes."""
        motor = {"pos_calibrated": self.homed, "runstop_on": self.runstop,
                 "in_guarded_event": False, "is_moving": self.moving}
        return {
            "lift": {"pos": self.lift, "vel": 0.0, "force": 0.0, "timestamp_pc": 100.0,
                     "in_collision_stop": {"pos": False, "neg": self.guarded == "lift"},
                     "motor": {**motor, "effort_pct": self.lift_effort_pct}},
            "arm": {"pos": self.arm, "vel": 0.0, "force": 0.0, "timestamp_pc": 100.0,
                    "in_collision_stop": {"pos": False, "neg": False},
                    "motor": {**motor, "effort_pct": self.arm_effort_pct}},
            "omnibase": {"x": self.x, "y": self.y, "theta": self.theta, "effort": (0.0, 0.0, 0.0),
                         **{f"wheel_{i}": {**motor, "effort_pct": 0.0} for i in range(3)}},
            "end_of_arm": {
                "wrist_yaw": {"pos": self.wrist_yaw, "effort": 0.0, "is_moving": False,
                              "pos_calibrated": self.homed, "stall_overload": False},
                self.tool: {"pos": self.gripper_command / 100.0, "effort": 0.0,
                            "is_moving": False, "pos_calibrated": self.homed,
                            "stall_overload": False,
                            "gripper_conversion": {"aperture_m": self.gripper_command
                                                   / 100.0 * 0.150}},
            },
            "power_periph": {"runstop_event": self.runstop, "voltage": 15.0},
        }


HW = FakeServer()


def reset() -> FakeServer:
    """Start a fresh fake server and return it."""
    global HW
    HW = FakeServer()
    return HW


def record(name: str, *args: Any, **kwargs: Any) -> None:
    """Log a call."""
    HW.calls.append((name, args, kwargs))


def queue(name: str, *args: Any, **kwargs: Any) -> None:
    """Log a command and queue it until push_command()."""
    record(name, *args, **kwargs)
    HW.queued.append((name, args, kwargs))
