"""The ``fake`` driver: a :class:`~vpec_skills.interfaces.RobotDriver` on a :class:`FakeWorld`.

It keeps every command it receives in :attr:`FakeDriver.commands` so a test can check what a
skill sent, and offers the sim driver's fault hooks: a ``faults`` list for
:func:`vpec_skills.faults.wrap_faults`, the run-stop, and effort-limit faults to clear.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from vpec_fake.world import FakeWorld
from vpec_skills.errors import EffortLimitError, InvalidInputError, RunStopError
from vpec_skills.interfaces import RobotDriver
from vpec_skills.skills.safety import lockstep_wait
from vpec_skills.types import GroundTruth, Joint, RobotState, check_effort_fraction, check_joint

JOINT_LIMITS: dict[str, tuple[float, float]] = {
    "lift": (0.0, 1.1), "arm": (0.0, 0.52), "base": (-10.0, 10.0), "gripper": (0.0, 0.1),
    "wrist_yaw": (-1.4, 4.4),
}
"""Stretch-like position limits (m; wrist yaw rad)."""


class FakeDriver(RobotDriver):
    """Commands a :class:`FakeWorld` (its own, built from ``world_options``, unless given one).

    Args:
        world: the world to command; a new ``FakeWorld(**world_options)`` when None.
        raise_on_fault: make :meth:`state` raise :class:`EffortLimitError` once a fault is set,
            as a driver that reports faults by raising would.
        faults: fault entries (``{kind, start, ...}``) that
            :func:`vpec_skills.faults.wrap_faults` injects, like a sim scene's ``faults:``.
        world_options: :class:`FakeWorld` fields (``stiffness=300.0``, ``object_xy=None``...).
    """

    latency = 0.0
    """Frame-time seconds from a command to its effect: the world acts on it at once. Stated,
    so that a skill's dead time (``SkillContext.latency``) does not fall back to the wall time
    a step took, which would make a run on a loaded machine differ."""

    def __init__(
        self,
        world: FakeWorld | None = None,
        raise_on_fault: bool = False,
        faults: Sequence[Mapping[str, Any]] | None = None,
        **world_options: Any,
    ) -> None:
        self.world = world if world is not None else FakeWorld(**world_options)
        self.raise_on_fault = raise_on_fault
        self.commands: list[tuple[str, str, float]] = []
        self.fault_specs = [dict(f) for f in (faults or [])]

    def connect(self) -> None:
        pass

    def close(self) -> None:
        self.stop()

    def _check_ready(self) -> None:
        if self.world.runstop:
            raise RunStopError(
                "the run-stop is engaged; call release_runstop() first", frozenset({"runstop"})
            )

    def state(self) -> RobotState:
        """Positions (base = odometry), efforts as fractions of full scale, faults, motion."""
        w = self.world
        if self.raise_on_fault and w.faults:
            raise EffortLimitError("lift over its effort limit", frozenset(w.faults))
        moving = any(
            abs(w.targets[j] - v) > 1e-5
            for j, v in (("lift", w.lift), ("base", w.odom), ("arm", w.arm),
                         ("wrist_yaw", w.wrist_yaw))
        )
        faults = set(w.faults) | ({"runstop"} if w.runstop else set())
        return RobotState(
            timestamp=w.t,
            positions={"lift": w.lift, "base": w.odom, "arm": w.arm, "gripper": w.aperture,
                       "wrist_yaw": w.wrist_yaw},
            efforts={"lift": -w.force() / w.lift_max_force, "base": 0.0, "arm": 0.0,
                     "gripper": 0.0, "wrist_yaw": 0.0},
            faults=frozenset(faults),
            moving=moving,
        )

    @staticmethod
    def _clip(joint: Joint, value: float, what: str = "target") -> float:
        if not math.isfinite(value):
            raise InvalidInputError(f"{joint}: {what} must be a finite number, got {value!r}")
        lo, hi = JOINT_LIMITS[joint]
        return min(max(value, lo), hi)

    def move_to(self, joint: Joint, value: float) -> None:
        """Aim ``joint`` at ``value``, clipped to its limits."""
        target = self._clip(check_joint(joint), float(value))
        self._check_ready()
        self.commands.append(("move_to", joint, value))
        self.world.targets[joint] = target

    def move_by(self, joint: Joint, delta: float) -> None:
        """Move ``joint``'s aim by ``delta``, clipped to its limits."""
        self._clip(check_joint(joint), float(delta), "delta")
        self._check_ready()
        self.commands.append(("move_by", joint, delta))
        self.world.targets[joint] = self._clip(joint, self.world.targets[joint] + float(delta))

    wait_call = staticmethod(lockstep_wait)
    """Lock-step: a command is slow on a loaded machine, never hung by the world."""

    def stop(self) -> None:
        w = self.world
        w.stops += 1
        self.commands.append(("stop", "all", 0.0))
        w.targets.update(lift=w.lift, base=w.odom, arm=w.arm, gripper=w.aperture)

    def runstop(self) -> None:
        """Engage the run-stop: every joint stops and commands raise :class:`RunStopError`."""
        self.stop()
        self.world.runstop = True

    def release_runstop(self) -> None:
        """Release the run-stop."""
        self.world.runstop = False

    def clear_faults(self) -> None:
        """Clear the effort-limit faults."""
        self.world.faults.clear()

    def joint_limits(self) -> dict[str, tuple[float, float]]:
        return dict(JOINT_LIMITS)

    def set_effort_limit(self, joint: Joint, fraction: float) -> None:
        self.world.limits[check_joint(joint)] = check_effort_fraction(joint, fraction)

    def effort_limits(self) -> dict[str, float]:
        return dict(self.world.limits)

    def max_efforts(self) -> dict[str, float]:
        return {"lift": self.world.lift_max_force}

    def wait_until_idle(self, timeout: float) -> bool:
        """Step the world (frame by frame, as camera reads do) until the lift, base and arm
        reach their targets; False if ``timeout`` seconds of world time passed first."""
        w = self.world
        frames = math.floor(max(0.0, float(timeout)) * w.rate + 1e-9)
        for _ in range(frames):
            if not self.state().moving:
                break
            w.step()
        return not self.state().moving

    def ground_truth(self) -> GroundTruth:
        """The world's true force, fingertip contacts, centre of pressure and object."""
        w = self.world
        f = w.force()
        objects = {}
        if w.object_xy is not None:
            objects["penny"] = (w.object_xy[0], w.object_xy[1], w.object_z, 0.0)
        tips = np.array(w.tips()) if f > 0 else np.zeros((0, 2))
        return GroundTruth(
            timestamp=w.t, force=f, fingertips=tips,
            cop=w.centre() if f > 0 else None, objects=objects, held={"penny": w.held},
        )
