"""The ``stretch`` driver: vpec-skills' RobotDriver on Hello Robot's stretch_body (0.7.x).

Units: the driver API is SI (m, rad, m/s); stretch_body takes metres for the lift, arm and base,
radians for the wrist yaw, and percent for the gripper (see :mod:`vpec_stretch.gripper`).
Contact thresholds are effort percent (-100..100) in stretch_body. The lift spends a constant
effort holding itself against gravity (its ``i_feedforward`` current, ``h`` percent), so the driver
measures lift effort from that hold: ``efforts["lift"] = (effort_pct - h) / 100`` is 0 at rest and
negative when the gripper presses down. ``set_effort_limit(joint, f)`` passes
``contact_thresh_pos = h + 100 f`` / ``contact_thresh_neg = h - 100 f`` (h = 0 for the arm; the
base takes ``contact_thresh = 100 f``) with every later command of that joint, so the firmware's
guarded contact stops it, and ``state()`` also flags and stops any joint whose effort passes its
limit.

stretch_body is imported lazily in :meth:`StretchDriver.connect`: off a robot it raises or calls
``sys.exit(1)``, which becomes one :class:`~vpec_skills.errors.DriverUnavailableError` naming
what is missing. Every stretch_body call is wrapped: on any failure the robot is stopped and a
:class:`~vpec_skills.errors.DriverError` carries the original exception.
"""

from __future__ import annotations

import importlib
import logging
import math
import os
from collections import deque
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

from vpec_skills.effort import trip_effort_limits
from vpec_skills.errors import (
    DriverError,
    DriverUnavailableError,
    InvalidInputError,
    NotHomedError,
    RunStopError,
    UnsupportedCommandError,
)
from vpec_skills.interfaces import RobotDriver
from vpec_skills.types import JOINTS, Joint, RobotState, check_effort_fraction, check_joint
from vpec_stretch.gripper import GripperModel, gripper_model, model_for_robot

log = logging.getLogger(__name__)

T = TypeVar("T")

PRISMATIC: tuple[Joint, ...] = ("lift", "arm")
VELOCITY_JOINTS: tuple[Joint, ...] = ("lift", "arm", "base")
EOA_NAMES: dict[str, str] = {"wrist_yaw": "wrist_yaw", "gripper": "stretch_gripper"}
NOMINAL_WRIST_YAW = (-1.39, 4.42)
CONFIG_FILES = ("stretch_configuration_params.yaml", "stretch_user_params.yaml")
LEGACY_FILES = ("stretch_re1_factory_params.yaml", "stretch_re1_user_params.yaml")


def _fleet_problem() -> str | None:
    """What is missing for stretch_body to find the robot's parameters, or None."""
    path, fid = os.environ.get("HELLO_FLEET_PATH"), os.environ.get("HELLO_FLEET_ID")
    unset = [n for n, v in (("HELLO_FLEET_PATH", path), ("HELLO_FLEET_ID", fid)) if not v]
    if unset:
        return (
            f"{' and '.join(unset)} not set: stretch_body reads them to find the robot's "
            "parameter YAML files (on a Stretch they are exported by ~/.bashrc, e.g. "
            "HELLO_FLEET_PATH=$HOME/stretch_user HELLO_FLEET_ID=stretch-se3-3001)"
        )
    fleet_dir = Path(str(path)) / str(fid)
    if all((fleet_dir / f).is_file() for f in CONFIG_FILES) or all(
        (fleet_dir / f).is_file() for f in LEGACY_FILES
    ):
        return None
    return (
        f"the robot's parameter files {' and '.join(CONFIG_FILES)} are not in {fleet_dir} "
        "(HELLO_FLEET_PATH/HELLO_FLEET_ID); stretch_body exits without them"
    )


class StretchDriver(RobotDriver):
    """Hello Robot's Stretch (RE1, RE2, SE3) through stretch_body, in SI units.

    Args:
        model: gripper percent <-> aperture model: "auto" (from the robot's model_name), "re1",
            "re2", "se3", "stretch_body" (the robot's own gripper_conversion parameters), a
            mapping of :class:`~vpec_stretch.gripper.GripperModel` fields, or a model.
        home: home the robot in :meth:`connect` when it is not homed (it moves every joint to
            its hard stops!) instead of raising NotHomedError.
        speeds: joint -> speed (m/s, rad/s) for position moves; None keeps stretch_body's defaults.
        effort_limits: joint -> initial effort limit as a fraction (0..1] of full effort.
        check_fleet: check HELLO_FLEET_PATH/ID and the YAML files before importing stretch_body.
    """

    def __init__(
        self,
        model: str | Mapping[str, Any] | GripperModel = "auto",
        home: bool = False,
        speeds: Mapping[str, float] | None = None,
        effort_limits: Mapping[str, float] | None = None,
        check_fleet: bool = True,
    ) -> None:
        self._model_spec = model
        self._model: GripperModel | None = None
        self._home = bool(home)
        self._speeds = {check_joint(j): float(v) for j, v in (speeds or {}).items()}
        self._limits: dict[str, float] = {}
        for j, f in (effort_limits or {}).items():
            self._limits[check_joint(j)] = check_effort_fraction(j, f)
        self._check_fleet = check_fleet
        self._robot: Any = None
        self._latched: set[str] = set()
        self._hold: dict[str, float] = {}
        self.clipped: deque[tuple[str, float, float]] = deque(maxlen=100)
        """The latest targets clipped to a joint's limits: (joint, asked, commanded)."""

    # ----------------------------------------------------------------- connection
    @property
    def robot(self) -> Any:
        """The stretch_body ``Robot`` (for advanced use); raises when not connected."""
        if self._robot is None:
            raise DriverError("the stretch driver is not connected; call connect() or use 'with'")
        return self._robot

    @property
    def gripper(self) -> GripperModel:
        """The gripper percent <-> aperture model in use."""
        if self._model is None:
            raise DriverError("the gripper model is chosen on connect(); connect first")
        return self._model

    def connect(self) -> None:
        if self._robot is not None:
            return
        if self._check_fleet:
            problem = _fleet_problem()
            if problem:
                raise DriverUnavailableError(f"stretch driver unavailable: {problem}")
        module = self._import_stretch_body()
        try:
            robot = module.Robot()
        except (Exception, SystemExit) as exc:
            raise DriverUnavailableError(
                f"stretch driver unavailable: stretch_body.robot.Robot() failed "
                f"({type(exc).__name__}: {exc}); check the robot's parameter YAML files and "
                "run stretch_robot_system_check.py"
            ) from exc
        try:
            ok = robot.startup()
        except (Exception, SystemExit) as exc:
            self._safe_disconnect(robot)
            raise DriverError(
                f"stretch_body Robot.startup() failed: {type(exc).__name__}: {exc}"
            ) from exc
        if not ok:
            self._safe_disconnect(robot)
            raise DriverError(
                "stretch_body Robot.startup() returned False: another process holds the robot "
                "(run stretch_free_robot_process.py) or a USB device did not answer (run "
                "stretch_robot_system_check.py)"
            )
        self._robot = robot
        try:
            self._hold = {"lift": self._hold_effort(robot, "lift")}
            self._model = self._resolve_model(robot)
            self._check_ready(robot)
        except BaseException:
            self._robot = None
            self._safe_disconnect(robot)
            raise

    def _import_stretch_body(self) -> Any:
        try:
            return importlib.import_module("stretch_body.robot")
        except ImportError as exc:
            raise DriverUnavailableError(
                f"stretch driver unavailable: the stretch_body package cannot be imported "
                f"({exc}); install it on the robot with `pip install 'vpec-skills[stretch]'` "
                "(package hello-robot-stretch-body)"
            ) from exc
        except SystemExit as exc:
            problem = _fleet_problem() or (
                "the robot's parameter YAML files (stretch_configuration_params.yaml, "
                "stretch_user_params.yaml under HELLO_FLEET_PATH/HELLO_FLEET_ID) are missing or "
                "invalid"
            )
            raise DriverUnavailableError(
                f"stretch driver unavailable: importing stretch_body exited (code {exc.code}): "
                f"{problem}"
            ) from None
        except Exception as exc:
            raise DriverUnavailableError(
                f"stretch driver unavailable: importing stretch_body failed "
                f"({type(exc).__name__}: {exc}); it needs HELLO_FLEET_PATH, HELLO_FLEET_ID, the "
                "robot's parameter YAML files and its own dependencies (pyrealsense2, cv2, ...)"
            ) from exc

    def _resolve_model(self, robot: Any) -> GripperModel:
        spec = self._model_spec
        if isinstance(spec, str) and spec.lower() == "auto":
            return model_for_robot(str(robot.params.get("model_name", "SE3")))
        if isinstance(spec, str) and spec.lower() == "stretch_body":
            grip = robot.end_of_arm.get_joint("stretch_gripper")
            conv = grip.gripper_conversion
            return GripperModel(
                "stretch_body",
                open_pct=float(conv.open_robotis - conv.closed_robotis),
                open_aperture_m=float(conv.open_aperture_m - conv.closed_aperture_m),
                max_open_pct=float(grip.pct_max_open),
            )
        return gripper_model(spec)

    def _check_ready(self, robot: Any) -> None:
        if self._runstopped():
            raise RunStopError(
                "the Stretch is run-stopped (the runstop button glows red or blinks): press it "
                "to release, then reconnect",
                frozenset({"runstop"}),
            )
        if not robot.is_homed():
            if not self._home:
                raise NotHomedError(
                    "the Stretch is not homed: run stretch_robot_home.py (the joints move to "
                    "their hard stops) or pass home=True"
                )
            self._call("Robot.home", robot.home)
            if not robot.is_homed():
                raise NotHomedError("Robot.home() finished but the robot still reports not homed")

    def close(self) -> None:
        robot = self._robot
        if robot is None:
            return
        self.stop()
        self._robot = None
        self._safe_disconnect(robot)

    @staticmethod
    def _safe_disconnect(robot: Any) -> None:
        try:
            robot.stop()
        except (Exception, SystemExit) as exc:
            log.warning("stretch_body Robot.stop() failed: %s: %s", type(exc).__name__, exc)

    # ----------------------------------------------------------------- safety
    def stop(self) -> None:
        """Hold every joint where it is (stretch_ros' stop: zero-length moves), never raising."""
        robot = self._robot
        if robot is None:
            return
        steps: list[tuple[str, Callable[[], Any]]] = [
            ("base.translate_by(0)", lambda: robot.base.translate_by(0.0)),
            ("arm.move_by(0)", lambda: robot.arm.move_by(0.0)),
            ("lift.move_by(0)", lambda: robot.lift.move_by(0.0)),
            ("push_command", robot.push_command),
        ]
        for j in EOA_NAMES.values():
            steps.append((f"end_of_arm.move_by({j}, 0)", self._eoa_hold(robot, j)))
        for what, fn in steps:
            try:
                fn()
            except (Exception, SystemExit) as exc:
                log.warning("stop: stretch_body %s failed: %s: %s", what, type(exc).__name__, exc)

    @staticmethod
    def _eoa_hold(robot: Any, name: str) -> Callable[[], Any]:
        return lambda: robot.end_of_arm.move_by(name, 0.0)

    def _call(self, what: str, fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        """Call stretch_body; on any failure stop the robot and raise a DriverError."""
        try:
            return fn(*args, **kwargs)
        except (Exception, SystemExit) as exc:
            self.stop()
            raise DriverError(f"stretch_body {what} failed: {type(exc).__name__}: {exc}") from exc

    def _runstopped(self) -> bool:
        robot = self._robot
        if robot is None:
            return False
        if robot.pimu.status.get("runstop_event"):
            return True
        motors = (robot.lift.motor, robot.arm.motor, robot.base.left_wheel, robot.base.right_wheel)
        return any(m.status.get("runstop_on") for m in motors)

    def _ready_to_move(self, joint: Joint) -> None:
        robot = self.robot
        if self._runstopped():
            self.stop()
            raise RunStopError(
                f"cannot move {joint}: the run-stop is engaged; release it (press the glowing "
                "button) first",
                frozenset({"runstop"}),
            )
        if joint in PRISMATIC and not getattr(robot, joint).motor.status.get("pos_calibrated"):
            raise NotHomedError(
                f"cannot move {joint}: it is not homed and stretch_body would ignore the command; "
                "run stretch_robot_home.py"
            )
        self._latched = {f for f in self._latched if not f.startswith(f"{joint}:")}

    # ----------------------------------------------------------------- limits
    def set_effort_limit(self, joint: Joint, fraction: float) -> None:
        self._limits[check_joint(joint)] = check_effort_fraction(joint, fraction)

    def effort_limits(self) -> dict[str, float]:
        """Active limits; joints without one report the robot's default contact thresholds,
        as the smaller margin from the hold effort (fraction of full effort)."""
        out: dict[str, float] = {j: 1.0 for j in JOINTS}
        robot = self._robot
        if robot is not None:
            for j in PRISMATIC:
                cm = getattr(robot, j).params["contact_models"]["effort_pct"]
                neg, pos = (float(v) for v in cm["contact_thresh_default"])
                hold = self._hold.get(j, 0.0)
                out[j] = min(1.0, max(0.01, min(pos - hold, hold - neg) / 100.0))
            cmb = robot.base.params["contact_models"]["effort_pct"]
            out["base"] = min(1.0, max(0.01, abs(cmb["contact_thresh_translate_default"]) / 100))
        out.update(self._limits)
        return out

    def _thresholds(self, joint: Joint) -> dict[str, float]:
        f = self._limits.get(joint)
        if f is None:
            return {}
        if joint == "base":
            return {"contact_thresh": 100.0 * f}
        hold = self._hold.get(joint, 0.0)
        return {
            "contact_thresh_pos": min(100.0, hold + 100.0 * f),
            "contact_thresh_neg": max(-100.0, hold - 100.0 * f),
        }

    def _hold_effort(self, robot: Any, joint: str) -> float:
        """Effort percent the joint spends at rest (the lift's gravity feedforward), or 0."""
        dev = getattr(robot, joint)
        try:
            return float(dev.motor.current_to_effort_pct(float(dev.i_feedforward)))
        except (AttributeError, TypeError, ValueError):
            return 0.0

    def joint_limits(self) -> dict[str, tuple[float, float]]:
        robot = self.robot
        out: dict[str, tuple[float, float]] = {}
        for j in PRISMATIC:
            lo, hi = getattr(robot, j).get_soft_motion_limits()
            out[j] = (float(lo), float(hi))
        out["base"] = (-math.inf, math.inf)
        yaw = robot.end_of_arm.get_joint("wrist_yaw")
        try:
            a, b = (float(yaw.ticks_to_world_rad(t)) for t in yaw.params["range_t"])
            out["wrist_yaw"] = (min(a, b), max(a, b))
        except (AttributeError, KeyError, TypeError):
            out["wrist_yaw"] = NOMINAL_WRIST_YAW
        out["gripper"] = self.gripper.limits()
        return out

    def _clip(self, joint: Joint, value: float) -> float:
        if not math.isfinite(value):
            raise InvalidInputError(f"target of {joint} must be finite, got {value}")
        lo, hi = self.joint_limits()[joint]
        clipped = min(max(value, lo), hi)
        if clipped != value:
            self.clipped.append((joint, value, clipped))
            log.warning("%s target %.4g is outside [%.4g, %.4g]; clipped to %.4g",
                        joint, value, lo, hi, clipped)
        return clipped

    # ----------------------------------------------------------------- motion
    def _speed(self, joint: Joint) -> dict[str, float]:
        v = self._speeds.get(joint)
        if v is None:
            return {}
        return {"v_r" if joint in EOA_NAMES else "v_m": v}

    def move_to(self, joint: Joint, value: float) -> None:
        joint = check_joint(joint)
        self._ready_to_move(joint)
        target = self._clip(joint, float(value))
        robot = self.robot
        if joint in PRISMATIC:
            dev = getattr(robot, joint)
            kw = {**self._speed(joint), **self._thresholds(joint)}
            self._call(f"{joint}.move_to", dev.move_to, target, **kw)
            self._call("push_command", robot.push_command)
        elif joint == "base":
            dx = target - float(robot.base.status["x"])
            kw = {**self._speed(joint), **self._thresholds(joint)}
            self._call("base.translate_by", robot.base.translate_by, dx, **kw)
            self._call("push_command", robot.push_command)
        elif joint == "wrist_yaw":
            self._call("end_of_arm.move_to", robot.end_of_arm.move_to, "wrist_yaw", target,
                       **self._speed(joint))
        else:
            pct = self.gripper.aperture_to_pct(target)
            self._call("end_of_arm.move_to", robot.end_of_arm.move_to, "stretch_gripper", pct,
                       **self._speed(joint))

    def move_by(self, joint: Joint, delta: float) -> None:
        joint = check_joint(joint)
        self._ready_to_move(joint)
        delta = float(delta)
        if not math.isfinite(delta):
            raise InvalidInputError(f"motion of {joint} must be finite, got {delta}")
        robot = self.robot
        if joint in PRISMATIC:
            dev = getattr(robot, joint)
            kw = {**self._speed(joint), **self._thresholds(joint)}
            self._call(f"{joint}.move_by", dev.move_by, delta, **kw)
            self._call("push_command", robot.push_command)
        elif joint == "base":
            kw = {**self._speed(joint), **self._thresholds(joint)}
            self._call("base.translate_by", robot.base.translate_by, delta, **kw)
            self._call("push_command", robot.push_command)
        elif joint == "wrist_yaw":
            self._call("end_of_arm.move_by", robot.end_of_arm.move_by, "wrist_yaw", delta,
                       **self._speed(joint))
        else:
            now = self.state().positions["gripper"]
            self.move_to("gripper", now + delta)

    def rotate_by(self, angle: float, speed: float | None = None) -> None:
        """Rotate the base in place by ``angle`` (rad, counter-clockwise); a Stretch-only extra."""
        self._ready_to_move("base")
        kw: dict[str, float] = dict(self._thresholds("base"))
        if speed is not None:
            kw["v_r"] = float(speed)
        self._call("base.rotate_by", self.robot.base.rotate_by, float(angle), **kw)
        self._call("push_command", self.robot.push_command)

    def supports_velocity(self, joint: Joint) -> bool:
        return joint in VELOCITY_JOINTS

    def set_velocity(self, joint: Joint, velocity: float) -> None:
        joint = check_joint(joint)
        if joint not in VELOCITY_JOINTS:
            raise UnsupportedCommandError(
                f"the stretch driver has no velocity mode for {joint!r}; velocity joints: "
                f"{', '.join(VELOCITY_JOINTS)}"
            )
        self._ready_to_move(joint)
        v = float(velocity)
        if not math.isfinite(v):
            raise InvalidInputError(f"velocity of {joint} must be finite, got {velocity}")
        robot = self.robot
        if joint == "base":
            self._call("base.set_translate_velocity", robot.base.set_translate_velocity, v,
                       **self._thresholds(joint))
        else:
            dev = getattr(robot, joint)
            self._call(f"{joint}.set_velocity", dev.set_velocity, v, **self._thresholds(joint))
        self._call("push_command", robot.push_command)

    def wait_until_idle(self, timeout: float) -> bool:
        robot = self.robot
        done = self._call("wait_command", robot.wait_command, timeout=float(timeout))
        if self._runstopped():
            self.stop()
            raise RunStopError("the run-stop was pressed during the motion", frozenset({"runstop"}))
        if done is None:
            return not self.state().moving
        return bool(done)

    # ----------------------------------------------------------------- state
    def state(self) -> RobotState:
        robot = self.robot
        s = self._call("get_status", robot.get_status)
        eoa = s["end_of_arm"]
        pos: dict[str, float] = {
            "lift": float(s["lift"]["pos"]),
            "arm": float(s["arm"]["pos"]),
            "base": float(s["base"]["x"]),
            "wrist_yaw": float(eoa["wrist_yaw"]["pos"]),
            "gripper": self.gripper.pct_to_aperture(float(eoa["stretch_gripper"]["pos_pct"])),
        }
        wheels = (s["base"]["left_wheel"], s["base"]["right_wheel"])
        base_effort = max((float(w.get("effort_pct", 0.0)) for w in wheels), key=abs)
        eff: dict[str, float] = {
            "lift": (float(s["lift"]["motor"]["effort_pct"]) - self._hold.get("lift", 0.0)) / 100,
            "arm": float(s["arm"]["motor"]["effort_pct"]) / 100.0,
            "base": base_effort / 100.0,
            "wrist_yaw": float(eoa["wrist_yaw"]["effort"]) / 100.0,
            "gripper": float(eoa["stretch_gripper"]["effort"]) / 100.0,
        }
        faults: set[str] = set(self._latched)
        if s["pimu"].get("runstop_event"):
            faults.add("runstop")
        motors = {"lift": [s["lift"]["motor"]], "arm": [s["arm"]["motor"]], "base": list(wheels)}
        moving = False
        for j, ms in motors.items():
            for m in ms:
                if m.get("runstop_on"):
                    faults.add("runstop")
                if m.get("in_guarded_event"):
                    faults.add(f"{j}:guarded_contact")
                if m.get("in_safety_event"):
                    faults.add(f"{j}:safety_event")
                moving = moving or bool(m.get("is_moving") or m.get("is_mg_moving"))
        for j, name in EOA_NAMES.items():
            if eoa[name].get("stall_overload"):
                faults.add(f"{j}:stall_overload")
        faults |= trip_effort_limits(eff, self._limits, self._latched, self._stop_joint)
        if s["pimu"].get("over_tilt_alert"):
            faults.add("over_tilt")
        ts = float(s["lift"].get("timestamp_pc") or s["base"].get("timestamp_pc") or 0.0)
        return RobotState(ts, pos, eff, frozenset(faults), moving)

    def _stop_joint(self, joint: str) -> None:
        robot = self.robot
        try:
            if joint in PRISMATIC:
                getattr(robot, joint).move_by(0.0)
                robot.push_command()
            elif joint == "base":
                robot.base.translate_by(0.0)
                robot.push_command()
            else:
                robot.end_of_arm.move_by(EOA_NAMES[joint], 0.0)
        except (Exception, SystemExit) as exc:
            log.warning("stopping %s failed (%s); stopping everything", joint, exc)
            self.stop()
