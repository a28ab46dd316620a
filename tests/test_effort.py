"""A driver's own effort limits: which joints trip, and each stops once."""

from __future__ import annotations

from vpec_skills.effort import trip_effort_limits


def test_trips_once_until_unlatched() -> None:
    stopped: list[str] = []
    latched: set[str] = set()
    limits = {"lift": 0.2, "arm": 0.5, "gripper": 0.1}
    efforts = {"lift": -0.3, "arm": 0.4}
    assert trip_effort_limits(efforts, limits, latched, stopped.append) == {"lift:effort_limit"}
    assert trip_effort_limits(efforts, limits, latched, stopped.append) == {"lift:effort_limit"}
    assert stopped == ["lift"]
    latched.clear()
    trip_effort_limits(efforts, limits, latched, stopped.append)
    assert stopped == ["lift", "lift"]
    assert trip_effort_limits({"lift": 0.1}, limits, set(), stopped.append) == set()
