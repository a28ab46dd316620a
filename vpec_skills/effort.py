"""Effort limits that a driver enforces itself, beside its robot's own guarded contact."""

from __future__ import annotations

from collections.abc import Callable, Mapping


def trip_effort_limits(
    efforts: Mapping[str, float],
    limits: Mapping[str, float],
    latched: set[str],
    stop: Callable[[str], object],
) -> set[str]:
    """The ``<joint>:effort_limit`` faults of the joints whose effort magnitude passes their
    limit (both fractions of full effort).

    ``stop(joint)`` runs the first time a joint trips; ``latched`` remembers the trip so that
    later reads do not stop again, until the driver drops the joint's entry on its next command.
    """
    tripped: set[str] = set()
    for joint, limit in limits.items():
        if joint in efforts and abs(efforts[joint]) > limit:
            flag = f"{joint}:effort_limit"
            tripped.add(flag)
            if flag not in latched:
                latched.add(flag)
                stop(joint)
    return tripped
