"""Ctrl-C and SIGTERM for the ``vpec`` commands: the first winds down, the second exits now.

The first SIGINT or SIGTERM raises ``KeyboardInterrupt`` in the main thread, as Ctrl-C always
does, so a running skill stops the robot and ends ``CANCELLED`` (``INTERRUPTED``) and the
command writes what it has before it exits 130 (SIGINT) or 143 (SIGTERM). A second signal
while it winds down calls every registered stop (the robot's ``stop()``, each bounded by a
watchdog) and exits at once with the same code, skipping whatever is left to write.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Callable
from types import FrameType
from typing import Any

from vpec_skills.utils import HELD_SIGNALS

SIGNALS = HELD_SIGNALS
STOP_TIMEOUT_S = 1.0
"""Wall-clock seconds each stop may take at the second signal before it is given up on."""


class Interrupts:
    """The signal handling of one ``vpec`` command (see the module docstring)."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._stops: list[Callable[[], Any]] = []
        self._previous: dict[int, Any] = {}
        self.exit = os._exit

    @property
    def exit_code(self) -> int:
        """128 + the first signal's number: 130 for SIGINT (or a plain KeyboardInterrupt)."""
        return 128 + (self.signum or signal.SIGINT)

    @property
    def name(self) -> str:
        """The first signal's name ("SIGINT" also for a KeyboardInterrupt not from a signal)."""
        return signal.Signals(self.signum or signal.SIGINT).name

    def add_stop(self, fn: Callable[[], Any]) -> None:
        """Call ``fn`` (stop the robot) before exiting at a second signal."""
        self._stops.append(fn)

    def remove_stop(self, fn: Callable[[], Any]) -> None:
        """Forget a stop added with :meth:`add_stop` (its driver is closed)."""
        with contextlib.suppress(ValueError):
            self._stops.remove(fn)

    def install(self) -> Interrupts:
        """Handle SIGINT and SIGTERM from now on (main thread only; elsewhere a no-op)."""
        global _current
        if threading.current_thread() is threading.main_thread():
            for s in SIGNALS:
                self._previous[s] = signal.signal(s, self.handle)
        _current = self
        return self

    def restore(self) -> None:
        """Put back the handlers found by :meth:`install`."""
        global _current
        for s, h in self._previous.items():
            signal.signal(s, h)
        self._previous.clear()
        if _current is self:
            _current = None

    def handle(self, signum: int, frame: FrameType | None) -> None:
        """The handler: the first signal raises KeyboardInterrupt, a second exits now."""
        if self.signum is None:
            self.signum = signum
            raise KeyboardInterrupt
        self.stop_and_exit()

    def stop_and_exit(self) -> None:
        """Stop the robot through every registered stop, then exit with :attr:`exit_code`."""
        from vpec_skills.skills.safety import call_with_timeout

        for fn in list(self._stops):
            with contextlib.suppress(Exception):
                call_with_timeout("stop()", fn, STOP_TIMEOUT_S)
        print(f"vpec: {signal.Signals(self.signum or signal.SIGINT).name} again: robot stopped, "
              "exiting now", file=sys.stderr)
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        self.exit(self.exit_code)


_current: Interrupts | None = None


def current() -> Interrupts:
    """The installed :class:`Interrupts`, or a fresh uninstalled one (a command run directly)."""
    return _current if _current is not None else Interrupts()
