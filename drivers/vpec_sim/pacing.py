"""Real-time pacing: hold simulated time back to the wall clock (for a person watching).

Logic never reads the wall clock; only this sleep does, and only in real-time mode.
"""

from __future__ import annotations

import time


class Pacer:
    """Sleeps until the wall clock has caught up with simulated time (never runs ahead)."""

    def __init__(self) -> None:
        self.wall0: float | None = None

    def reset(self) -> None:
        """Forget the wall-clock origin (the next :meth:`wait` takes it anew)."""
        self.wall0 = None

    def wait(self, sim_time: float) -> None:
        """Sleep until ``sim_time`` s of wall time have passed since the origin."""
        now = time.monotonic()
        if self.wall0 is None:
            self.wall0 = now - sim_time
        lag = sim_time - (now - self.wall0)
        if lag > 0:
            time.sleep(lag)
