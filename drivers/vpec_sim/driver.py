"""The ``sim`` driver: a :class:`~vpec_skills.interfaces.RobotDriver` on the simulated world,
with Stretch-like limits, guarded-contact faults and ground truth."""

from __future__ import annotations

import contextlib
import heapq
import itertools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from vpec_sim.clock import check_latency, default_latency
from vpec_sim.proprioception import DYNAMIXEL_REFRESH
from vpec_sim.scene import Scene
from vpec_sim.world import World
from vpec_skills.compliance import Compliance
from vpec_skills.errors import InvalidInputError, RunStopError
from vpec_skills.interfaces import RobotDriver
from vpec_skills.skills.safety import lockstep_wait
from vpec_skills.types import (
    GroundTruth,
    Joint,
    RobotState,
    check_effort_fraction,
    check_gripper,
    check_joint,
)

SURFACE_ERROR_STD = 0.003
"""How far (m, one standard deviation) a camera calibration's surface height is off: a ChArUco
board's pose is good to about a millimetre, its placement and the camera-to-robot transform to a
few more."""
CALIBRATIONS = Path(__file__).parent / "calibrations"


def bundled_compliance(gripper: str) -> Path:
    """The compliance calibration bundled for ``gripper``'s design (fitted on unit 0)."""
    return CALIBRATIONS / f"compliance_{gripper}_unit0.json"


class SimDriver(RobotDriver):
    """Simulated Stretch-like robot with a soft gripper (lock-step; see :mod:`vpec_sim`).

    Args:
        scene: preset name, YAML path, dict or :class:`~vpec_sim.scene.Scene` (default
            ``tendon_sensor``, or ``<gripper>_sensor`` when only ``gripper`` is given).
        seed: seeds the world's random imperfections (replaces the scene file's seed).
        gripper: "tendon" or "pneumatic", overriding the scene's.
        control_rate: control ticks per second.
        realtime: when True, :meth:`wait_until_idle` and camera reads pace simulated time to the
            wall clock (for watching); never use it in tests.
        latency: simulated seconds between a motion command and the moment the world acts on
            it (:mod:`vpec_sim.clock`): "auto" is the bundled estimator's frame-to-command
            latency for the gripper, 0 the lock-step world. :meth:`stop` and the run-stop act
            at once and drop the commands still in flight.
        gripper_unit: which unit of the gripper's design is mounted (its fingertips' stiffness
            is drawn from this, not from ``seed``; :mod:`vpec_sim.proprioception`).
        compliance: a compliance calibration file (``vpec calibrate compliance``) for the
            mounted unit; default the one bundled for the design, fitted on unit 0.
        surface_error: standard deviation (m) of the surface height :meth:`surface_lift`
            gives, as a camera calibration would (drawn once per world from ``seed``).
        overrides: other top-level scene keys (``sensor=False``, ``imperfections=False``, ...).
    """

    def __init__(
        self,
        scene: str | Path | dict[str, Any] | Scene | None = None,
        seed: int = 0,
        gripper: str | None = None,
        control_rate: float = 30.0,
        realtime: bool = False,
        latency: float | str = "auto",
        gripper_unit: int = 0,
        compliance: str | Path | None = None,
        surface_error: float = SURFACE_ERROR_STD,
        **overrides: Any,
    ) -> None:
        if gripper is not None:
            check_gripper(gripper)
            if scene is None:
                scene = f"{gripper}_sensor"
            overrides["gripper"] = gripper
        self.world = World(scene, seed=seed, control_rate=control_rate,
                           gripper_unit=int(gripper_unit), **overrides)
        self._polls = 0
        self._dxl: dict[str, float] = {}
        self._compliance_path = Path(compliance) if compliance is not None else None
        self._compliance: Compliance | None = None
        rng = np.random.default_rng([seed, 0x5AF])
        self._surface_error = float(rng.normal(0.0, surface_error)) if surface_error > 0 else 0.0
        self.world.realtime = bool(realtime)
        self.latency = (default_latency(self.world.info.gripper) if latency == "auto"
                        else check_latency(float(latency)))
        self._in_flight: list[tuple[float, int, Callable[[], None]]] = []
        self._order = itertools.count()
        self.world.substep_hooks.append(self._deliver)
        self.connected = False

    # ------------------------------------------------------------- lifecycle
    def connect(self) -> None:
        self.connected = True

    def close(self) -> None:
        self.stop()
        self.connected = False

    @property
    def realtime(self) -> bool:
        """Whether stepping is paced to the wall clock (for watching)."""
        return bool(self.world.realtime)

    @property
    def sim_time(self) -> float:
        """Simulated time (s)."""
        return self.world.time

    wait_call = staticmethod(lockstep_wait)
    """Lock-step: a command is slow on a loaded machine, never hung by the world."""

    effort_margin = 5.0
    """The largest carriage friction a world draws (N; :attr:`RobotDriver.effort_margin`)."""

    @property
    def gripper_unit(self) -> int:
        """Which unit of the gripper's design is mounted."""
        return self.world.gripper_unit

    @property
    def gripper(self) -> str:
        """The mounted gripper: "tendon" or "pneumatic"."""
        return self.world.info.gripper

    def reset(self, seed: int | None = None) -> None:
        """Back to the scene's initial state at time 0 (objects, robot, faults)."""
        self._in_flight.clear()
        self.world.reset(seed)

    # ------------------------------------------------------------- the clock
    def _send(self, act: Callable[[], None]) -> None:
        """Act now (lock-step) or once :attr:`latency` of simulated time has passed."""
        if self.latency <= 0.0:
            act()
            return
        heapq.heappush(self._in_flight, (self.world.time + self.latency, next(self._order), act))

    def _deliver(self, t: float) -> None:
        while self._in_flight and self._in_flight[0][0] <= t + 1e-9:
            heapq.heappop(self._in_flight)[2]()

    @property
    def in_flight(self) -> int:
        """Commands sent but not yet acted on."""
        return len(self._in_flight)

    # ------------------------------------------------------------- commands
    def _check_ready(self) -> None:
        if self.world.runstop:
            raise RunStopError(
                "the run-stop is engaged; call release_runstop() first", frozenset({"runstop"})
            )

    def move_to(self, joint: Joint, value: float) -> None:
        check_joint(joint)
        self._check_ready()
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InvalidInputError(f"{joint}: target must be a finite number, got {value!r}")
        self._send(lambda: self.world.command(joint, float(value)))

    def move_by(self, joint: Joint, delta: float) -> None:
        """Move ``joint`` by ``delta`` from its current goal (m, rad; gripper: aperture m)."""
        check_joint(joint)
        self._check_ready()
        if not isinstance(delta, (int, float)) or not math.isfinite(delta):
            raise InvalidInputError(f"{joint}: delta must be a finite number, got {delta!r}")
        # Relative to the commanded goal (the motor side), so small steps always move even
        # when a load deflects the joint away from its goal.
        self._send(lambda: self.world.command(joint, self.world.axes[joint].goal + float(delta)))

    def set_speed(self, joint: Joint, speed: float) -> None:
        """Cruise speed for later moves of ``joint`` (m/s or rad/s), capped at Stretch's maximum."""
        check_joint(joint)
        if not (isinstance(speed, (int, float)) and speed > 0 and math.isfinite(speed)):
            raise InvalidInputError(f"{joint}: speed must be positive, got {speed!r}")
        self._send(lambda: self.world.set_speed(joint, speed))

    def stop(self) -> None:
        self._in_flight.clear()
        with contextlib.suppress(Exception):
            self.world.stop()

    def clear_faults(self) -> None:
        """Clear every effort-limit fault (a new command on a joint also clears its own)."""
        for ax in self.world.axes.values():
            ax.faulted = False
        self.world.faults = {f for f in self.world.faults if not f.endswith(":effort_limit")}

    def runstop(self) -> None:
        """Engage the (simulated) run-stop: every joint stops and commands raise."""
        self._in_flight.clear()
        self.world.stop()
        self.world.runstop = True

    def release_runstop(self) -> None:
        """Release the run-stop."""
        self.world.runstop = False

    # ------------------------------------------------------------- state
    def state(self) -> RobotState:
        """Encoder positions (motor side; base = odometry), efforts as signed fractions of each
        joint's full-scale effort (:meth:`max_efforts`; a fault trips when one passes its
        :meth:`effort_limits` fraction for 50 ms), fault flags and whether any motion is running.

        Efforts are what a Stretch reports (:mod:`vpec_sim.proprioception`): the steppers'
        filtered commanded current, friction and drift included, in ticks; the Dynamixels'
        (wrist yaw, gripper) load, refreshed on every third call only."""
        w = self.world
        faults = set(w.faults)
        if w.runstop:
            faults.add("runstop")
        efforts = w.efforts()
        if self._polls % DYNAMIXEL_REFRESH == 0 or not self._dxl:
            self._dxl = {j: efforts[j] for j in ("wrist_yaw", "gripper")}
        self._polls += 1
        efforts.update(self._dxl)
        return RobotState(
            timestamp=w.time,
            positions=w.positions(),
            efforts=efforts,
            faults=frozenset(faults),
            moving=w.moving or bool(self._in_flight),
        )

    def joint_limits(self) -> dict[str, tuple[float, float]]:
        return {n: (a.spec.lo, a.spec.hi) for n, a in self.world.axes.items()}

    def set_effort_limit(self, joint: Joint, fraction: float) -> None:
        self.world.axes[check_joint(joint)].limit = check_effort_fraction(joint, fraction)

    def effort_limits(self) -> dict[str, float]:
        return {n: a.limit for n, a in self.world.axes.items()}

    def max_efforts(self) -> dict[str, float]:
        """Each joint's full-scale effort (N, N m; pneumatic gripper: fraction of max pressure)."""
        return {n: a.spec.max_effort for n, a in self.world.axes.items()}

    def compliance(self) -> Compliance:
        """The compliance calibration given for this unit, else the one bundled for the design
        (fitted on unit 0: within the design's spread of any other unit's spring)."""
        if self._compliance is None:
            path = self._compliance_path or bundled_compliance(self.gripper)
            self._compliance = Compliance.load(path)
        return self._compliance

    def surface_lift(self) -> float:
        """The lift position (m) at which the fingertips would meet the surface, as a camera
        calibration tells it: the truth plus this world's error (``surface_error``)."""
        w = self.world
        tip = float(w.tip_positions()[:, 2].min())
        return w.positions()["lift"] - tip + self._surface_error

    def supports_velocity(self, joint: Joint) -> bool:
        return check_joint(joint) in ("base", "arm", "lift", "wrist_yaw")

    def set_velocity(self, joint: Joint, velocity: float) -> None:
        """Move ``joint`` at ``velocity`` (toward its limit) until another command or stop()."""
        check_joint(joint)
        self._check_ready()
        if not math.isfinite(velocity):
            raise InvalidInputError(f"{joint}: velocity must be finite")
        if not self.supports_velocity(joint):
            super().set_velocity(joint, velocity)
        self._send(lambda: self._velocity(joint, velocity))

    def _velocity(self, joint: Joint, velocity: float) -> None:
        if velocity == 0.0:
            self.world.stop(joint)
            return
        ax = self.world.axes[joint]
        self.world.set_speed(joint, abs(velocity))
        self.world.command(joint, ax.spec.hi if velocity > 0 else ax.spec.lo)

    def wait_until_idle(self, timeout: float) -> bool:
        """Advance simulated time until every motion finished; False after ``timeout`` (sim s)."""
        w = self.world
        end = w.time + max(0.0, float(timeout))
        while (w.moving or self._in_flight) and w.time < end - 1e-9:
            w.step_tick()
        return not w.moving

    def step(self, n: int = 1) -> None:
        """Advance ``n`` control ticks (sim-only helper)."""
        for _ in range(int(n)):
            self.world.step_tick()

    def advance(self, seconds: float) -> None:
        """Advance simulated time by ``seconds`` (sim-only helper)."""
        self.world.advance(seconds)

    def press_until(self, force: float, step: float = 0.0005, max_travel: float = 0.12) -> float:
        """Lower the lift until the true force reaches ``force`` (N): straight to 1 mm above
        the surface (from the fingertips' true height), then steps of at most ``step`` (smaller
        for light targets), each finished and given 0.05 s to settle. Sim-only helper for
        scripted tests and pictures; stops early on a fault. Returns the force reached."""
        w = self.world
        gap = float(w.tip_positions()[:, 2].min())
        if gap > 0.001 and w.ground_truth().force <= 0.0:
            self.move_by("lift", -(gap - 0.001))
            self.wait_until_idle(5.0)
        fine = min(step, max(force, 0.2) / 4000.0)
        travelled = 0.0
        while w.ground_truth().force < force and travelled < max_travel and not w.faults:
            self.move_by("lift", -fine)
            travelled += fine
            self.wait_until_idle(1.0)
            w.advance(0.05)
        return float(w.ground_truth().force)

    @property
    def fault_specs(self) -> list[dict[str, Any]]:
        """The scene file's ``faults:`` entries (see :func:`vpec_skills.faults.wrap_faults`)."""
        return [dict(f) for f in self.world.scene.faults]

    def ground_truth(self) -> GroundTruth:
        """The world's true force, pressure, fingertip contacts and objects now."""
        gt: GroundTruth = self.world.ground_truth()
        return gt

    def __repr__(self) -> str:
        return f"SimDriver(scene={self.world.scene.name!r}, gripper={self.gripper!r})"
