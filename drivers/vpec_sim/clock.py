"""The honest clock: how late a command acts on the simulated world.

The world is lock-step, so estimating a frame costs no simulated time. On a robot it does: the
frame is exposed and transferred (about :data:`CAMERA_LATENCY`), then the estimator runs
(:data:`ESTIMATOR_P90`), and only then does the command go out. :class:`~vpec_sim.driver.SimDriver`
holds every motion command that long in simulated seconds before the world sees it, so the
skills are tested against the delay they will meet, and runs stay deterministic.
"""

from __future__ import annotations

from vpec_skills.errors import InvalidInputError
from vpec_skills.types import check_gripper

CAMERA_LATENCY = 0.020
"""Exposure midpoint plus readout and USB transfer of a 30 fps RGB camera (s)."""

ESTIMATOR_P90 = {"tendon": 0.035, "pneumatic": 0.075}
"""The bundled light models' ``estimate()`` time (crop, network, decode, warp back) charged per
command (s). ``vpec bench estimator`` (torch, 2 threads) on the 2-core development machine,
2026-12-18, measured a p90 of 19 ms (tendon) and 56 ms (pneumatic) with the machine quiet, and
a tendon p50 of 35 ms with other processes on it; these figures keep that margin."""


def default_latency(gripper: str) -> float:
    """Frame-to-command latency (s) of the bundled estimator for ``gripper`` on 2 CPU cores."""
    return CAMERA_LATENCY + ESTIMATOR_P90[check_gripper(gripper)]


def check_latency(latency: float) -> float:
    """``latency`` as a float, or a clear error when it is negative or not finite."""
    value = float(latency)
    if not 0.0 <= value < 5.0:
        raise InvalidInputError(f"command latency must lie in [0, 5) s, got {latency!r}")
    return value
