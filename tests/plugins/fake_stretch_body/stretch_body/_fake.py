"""Knobs and the call log of the fake stretch_body (test-only; the real library has no such module).

Tests set these before ``stretch_body.robot.Robot()`` is constructed and read ``CALLS`` after.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class FakeHardware:
    """What the fake robot looks like when it is constructed."""

    startup_ok: bool = True
    homed: bool = True
    runstop: bool = False
    robot_init_error: BaseException | None = None
    calls: list[tuple[str, tuple[Any, ...], dict[str, Any]]] = field(default_factory=list)

    def names(self) -> list[str]:
        """Just the ``device.method`` names of the recorded calls, in order."""
        return [c[0] for c in self.calls]

    def find(self, name: str) -> list[tuple[tuple[Any, ...], dict[str, Any]]]:
        """The (args, kwargs) of every call named ``name``."""
        return [(a, k) for n, a, k in self.calls if n == name]


HW = FakeHardware()


def reset() -> FakeHardware:
    """Start a fresh fake world and return it."""
    global HW
    HW = FakeHardware()
    return HW


def record(name: str, *args: Any, **kwargs: Any) -> None:
    """Append one call to the log."""
    HW.calls.append((name, args, kwargs))
