"""The ``stretch4`` driver: vpec-skills' RobotDriver on a Stretch 4's ``RobotClient``.

On a Stretch 4 a ``RobotServer`` daemon owns the hardware and runs its 100 Hz control loop;
this driver is one client of it (hello-robot-stretch4-body), so ROS 2, web teleop or another
client may hold it at the same time. Commands are queued on the subsystem clients and sent with
``push_command()``; status is read with ``pull_status()``.

Units: lift and arm m, base m along its heading (odometry ``x``; :meth:`Stretch4Driver.move_base`
moves it sideways too: the base is omnidirectional), wrist yaw rad. The gripper is an end-of-arm
tool: its aperture (m) is read from the server's ``gripper_conversion`` status and turned into
the tool's own command units through its ``ToolMetadata``, so any tool with metadata works.

Safety: the server's guarded contact (``set_guarded_contact_sensitivity``, mode
``contact_mode``) stops a joint that meets an unexpected force, beside the skills' own force
and effort limits; its trips show as ``<joint>:guarded_contact`` faults. Efforts are effort
percent / 100; the lift's is measured from what it spends holding itself at connect time, so
it reads 0 at rest and negative when the gripper presses down. Every client call is wrapped:
on any failure the robot is stopped and a :class:`~vpec_skills.errors.DriverError` carries the
original exception.
"""

from __future__ import annotations

import importlib
import logging
import math
from collections.abc import Callable, Mapping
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

log = logging.getLogger(__name__)

T = TypeVar("T")

PRISMATIC: tuple[Joint, ...] = ("lift", "arm")
VELOCITY_JOINTS: tuple[Joint, ...] = ("lift", "arm", "base")
MOTION_SUBSYSTEMS = ["lift", "arm", "omnibase", "end_of_arm"]
NOMINAL_WRIST_YAW = (math.radians(-65.0), math.radians(245.0))
INSTALL = "pip install 'vpec-skills[stretch4]'"


class Stretch4Driver(RobotDriver):
    """Hello Robot's Stretch 4 through its RobotServer, in SI units.

    Args:
        ip_address: the robot's address when running off-board; None for this computer.
        client_id: name this client reports to the server.
        contact_mode: the server's guarded-contact mode while connected (one of
            ``RobotClient.get_guarded_contact_modes()``: "default", "high_sensitivity_manipulation",
            ...); "default" is restored on close.
        home: home the robot in :meth:`connect` when it is not homed (every joint moves to its
            hard stops!) instead of raising NotHomedError.
        speeds: joint -> speed (m/s, rad/s) for position moves; None keeps the server's defaults.
        effort_limits: joint -> initial effort limit as a fraction (0..1] of full effort.
        server_timeout: seconds ``startup()`` waits for a server that is still starting; None
            does not wait.
    """

    def __init__(
        self,
        ip_address: str | None = None,
        client_id: str | None = None,
        contact_mode: str = "default",
        home: bool = False,
        speeds: Mapping[str, float] | None = None,
        effort_limits: Mapping[str, float] | None = None,
        server_timeout: float | None = None,
    ) -> None:
        self.ip_address = ip_address
        self.client_id = client_id
        self.contact_mode = contact_mode
        self._home = bool(home)
        self._speeds = {check_joint(j): float(v) for j, v in (speeds or {}).items()}
        self._limits: dict[str, float] = {
            check_joint(j): check_effort_fraction(j, f) for j, f in (effort_limits or {}).items()}
        self._server_timeout = server_timeout
        self._client: Any = None
        self._tool: Any = None
        self._hold = 0.0
        self._latched: set[str] = set()

    # ----------------------------------------------------------------- connection
    @property
    def client(self) -> Any:
        """The stretch4_body ``RobotClient`` (for advanced use); raises when not connected."""
        if self._client is None:
            raise DriverError("the stretch4 driver is not connected; call connect() or use 'with'")
        return self._client

    def connect(self) -> None:
        if self._client is not None:
            return
        module = _import_client()
        try:
            client = module.RobotClient(client_id=self.client_id, ip_address=self.ip_address)
        except (Exception, SystemExit) as exc:
            raise DriverUnavailableError(
                f"stretch4 driver unavailable: RobotClient() failed ({type(exc).__name__}: "
                f"{exc}); check the robot's parameters with stretch_system_check") from exc
        try:
            ok = client.startup(verbose=False, block_timeout_s=self._server_timeout)
        except (Exception, SystemExit) as exc:
            _disconnect(client)
            raise DriverError(
                f"RobotClient.startup() failed: {type(exc).__name__}: {exc}") from exc
        if not ok:
            running = _quietly(client.is_server_active, False)
            _disconnect(client)
            if not running:
                where = self.ip_address or "this computer"
                raise DriverUnavailableError(
                    f"stretch4 driver unavailable: no Stretch 4 RobotServer answers on {where}; "
                    "start it with `stretch_body_server --launch`")
            raise DriverError(
                "RobotClient.startup() returned False: the server runs as another user (see "
                "`stretch_body_server --kill`) or a subsystem did not start")
        self._client = client
        try:
            self._setup(client)
        except BaseException:
            self.stop()
            self._client = None
            _disconnect(client)
            raise

    def _setup(self, client: Any) -> None:
        modes = list(self._call("get_guarded_contact_modes", client.get_guarded_contact_modes))
        if self.contact_mode not in modes:
            raise InvalidInputError(
                f"contact_mode {self.contact_mode!r} is not one of the server's: "
                f"{', '.join(modes)}")
        self._call("set_guarded_contact_sensitivity", client.set_guarded_contact_sensitivity,
                   self.contact_mode)
        self._push()
        self._tool = getattr(getattr(client.end_of_arm, "gripper", None), "tool_metadata", None)
        if self._runstopped():
            raise RunStopError(
                "the Stretch 4 is run-stopped: release the run-stop button, then reconnect",
                frozenset({"runstop"}))
        if not self._call("is_homed", client.is_homed):
            if not self._home:
                raise NotHomedError(
                    "the Stretch 4 is not homed: run stretch_robot_home (the joints move to "
                    "their hard stops) or pass home=True")
            self._call("home", client.home)
            if not self._call("is_homed", client.is_homed):
                raise NotHomedError("RobotClient.home() finished but the robot is still not homed")
        self._pull()
        self._hold = float(client.status["lift"]["motor"]["effort_pct"])

    def close(self) -> None:
        client = self._client
        if client is None:
            return
        self.stop()
        if self.contact_mode != "default":
            _quietly(lambda: client.set_guarded_contact_sensitivity("default"), None)
            _quietly(client.push_command, None)
        self._client = None
        _disconnect(client)

    # ----------------------------------------------------------------- safety
    def stop(self) -> None:
        """Hold every joint where it is and stop the base now, never raising."""
        client = self._client
        if client is None:
            return
        eoa = client.end_of_arm
        steps: list[tuple[str, Callable[[], Any]]] = [
            ("omnibase.hard_stop", client.omnibase.hard_stop),
            ("lift.move_by(0)", lambda: client.lift.move_by(0.0)),
            ("arm.move_by(0)", lambda: client.arm.move_by(0.0)),
        ]
        for j in list(getattr(eoa, "joints", [])):
            steps.append((f"end_of_arm.quick_stop({j})", _bind(eoa.quick_stop, j)))
        steps.append(("push_command", client.push_command))
        for what, fn in steps:
            try:
                fn()
            except (Exception, SystemExit) as exc:
                log.warning("stop: RobotClient %s failed: %s: %s", what, type(exc).__name__, exc)

    def _call(self, what: str, fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        """Call the client; on any failure stop the robot and raise a DriverError."""
        try:
            return fn(*args, **kwargs)
        except (Exception, SystemExit) as exc:
            self.stop()
            raise DriverError(f"RobotClient {what} failed: {type(exc).__name__}: {exc}") from exc

    def _push(self) -> None:
        self._call("push_command", self.client.push_command)

    def _pull(self) -> None:
        self._call("pull_status", self.client.pull_status, blocking=False)

    def _runstopped(self) -> bool:
        client = self._client
        if client is None:
            return False
        self._pull()
        return bool(self._call("is_runstopped", client.is_runstopped))

    def _ready_to_move(self, joint: Joint) -> None:
        if self._runstopped():
            self.stop()
            raise RunStopError(
                f"cannot move {joint}: the run-stop is engaged; release it first",
                frozenset({"runstop"}))
        self._latched = {f for f in self._latched if not f.startswith(f"{joint}:")}

    def _queued(self, joint: Joint, accepted: Any) -> None:
        """Send what was queued; a command the client refused means the joint is not homed."""
        if accepted is False:
            self.stop()
            raise NotHomedError(
                f"cannot move {joint}: the Stretch 4 says it is not homed; run stretch_robot_home")
        self._push()

    # ----------------------------------------------------------------- limits
    def set_effort_limit(self, joint: Joint, fraction: float) -> None:
        self._limits[check_joint(joint)] = check_effort_fraction(joint, fraction)

    def effort_limits(self) -> dict[str, float]:
        out: dict[str, float] = dict.fromkeys(JOINTS, 1.0)
        out.update(self._limits)
        return out

    def joint_limits(self) -> dict[str, tuple[float, float]]:
        params = getattr(self.client, "robot_params", {}) or {}
        out: dict[str, tuple[float, float]] = {}
        for j, nominal in (("lift", (0.0, 1.2)), ("arm", (0.0, 0.55))):
            lo, hi = params.get(j, {}).get("range_m", nominal)
            out[j] = (float(lo), float(hi))
        out["base"] = (-math.inf, math.inf)
        deg = params.get("wrist_yaw", {}).get("range_deg")
        out["wrist_yaw"] = ((math.radians(deg[0]), math.radians(deg[1])) if deg
                            else NOMINAL_WRIST_YAW)
        if self._tool is not None:
            lo, hi = self._tool.aperture_range
            out["gripper"] = (float(lo), float(hi))
        return out

    def _clip(self, joint: Joint, value: float) -> float:
        if not math.isfinite(value):
            raise InvalidInputError(f"target of {joint} must be finite, got {value}")
        lo, hi = self.joint_limits()[joint]
        return min(max(value, lo), hi)

    # ----------------------------------------------------------------- motion
    def _tool_name(self) -> str:
        if self._tool is None:
            raise UnsupportedCommandError(
                "the Stretch 4's end of arm has no gripper tool with metadata")
        return str(self._tool.tool_name)

    def _v(self, joint: Joint) -> float | None:
        return self._speeds.get(joint)

    def move_to(self, joint: Joint, value: float) -> None:
        joint = check_joint(joint)
        if joint == "gripper":
            self._tool_name()
        self._ready_to_move(joint)
        target = self._clip(joint, float(value))
        c = self.client
        if joint in PRISMATIC:
            dev = getattr(c, joint)
            self._queued(joint, self._call(f"{joint}.move_to", dev.move_to, target,
                                           v_m=self._v(joint)))
        elif joint == "base":
            dx = target - float(c.status["omnibase"]["x"])
            self._queued(joint, self._call("omnibase.translate_by", c.omnibase.translate_by, dx,
                                           0.0, v_m=self._v(joint)))
        elif joint == "wrist_yaw":
            self._queued(joint, self._call("end_of_arm.move_to", c.end_of_arm.move_to,
                                           "wrist_yaw", target, v_r=self._v(joint)))
        else:
            cmd = float(self._tool.aperture_to_command(target))
            self._queued(joint, self._call("end_of_arm.move_to", c.end_of_arm.move_to,
                                           self._tool_name(), cmd, v_r=self._v(joint)))

    def move_by(self, joint: Joint, delta: float) -> None:
        joint = check_joint(joint)
        delta = float(delta)
        if not math.isfinite(delta):
            raise InvalidInputError(f"motion of {joint} must be finite, got {delta}")
        if joint in ("base", "gripper"):
            if joint == "base":
                self.move_base(delta, 0.0)
            else:
                self.move_to("gripper", self.state().positions["gripper"] + delta)
            return
        self._ready_to_move(joint)
        c = self.client
        if joint in PRISMATIC:
            dev = getattr(c, joint)
            self._queued(joint, self._call(f"{joint}.move_by", dev.move_by, delta,
                                           v_m=self._v(joint)))
        else:
            self._queued(joint, self._call("end_of_arm.move_by", c.end_of_arm.move_by,
                                           "wrist_yaw", delta, v_r=self._v(joint)))

    def move_base(self, dx: float, dy: float) -> None:
        """Translate the omnidirectional base by ``dx`` forward and ``dy`` left (m)."""
        if not (math.isfinite(dx) and math.isfinite(dy)):
            raise InvalidInputError(f"base motion must be finite, got ({dx}, {dy})")
        self._ready_to_move("base")
        c = self.client
        self._queued("base", self._call("omnibase.translate_by", c.omnibase.translate_by,
                                        float(dx), float(dy), v_m=self._v("base")))

    def rotate_by(self, angle: float, speed: float | None = None) -> None:
        """Rotate the base in place by ``angle`` (rad, counter-clockwise)."""
        self._ready_to_move("base")
        c = self.client
        self._queued("base", self._call("omnibase.rotate_by", c.omnibase.rotate_by, float(angle),
                                        v_r=speed))

    def supports_velocity(self, joint: Joint) -> bool:
        return joint in VELOCITY_JOINTS

    def set_velocity(self, joint: Joint, velocity: float) -> None:
        joint = check_joint(joint)
        if joint not in VELOCITY_JOINTS:
            raise UnsupportedCommandError(
                f"the stretch4 driver has no velocity mode for {joint!r}; velocity joints: "
                f"{', '.join(VELOCITY_JOINTS)}")
        if joint == "base":
            self.set_base_velocity(velocity, 0.0, 0.0)
            return
        v = float(velocity)
        if not math.isfinite(v):
            raise InvalidInputError(f"velocity of {joint} must be finite, got {velocity}")
        self._ready_to_move(joint)
        dev = getattr(self.client, joint)
        self._queued(joint, self._call(f"{joint}.set_velocity", dev.set_velocity, v))

    def set_base_velocity(self, vx: float, vy: float, wz: float) -> None:
        """Drive the base at ``vx`` forward, ``vy`` left (m/s) and ``wz`` (rad/s)."""
        if not all(math.isfinite(v) for v in (vx, vy, wz)):
            raise InvalidInputError(f"base velocity must be finite, got ({vx}, {vy}, {wz})")
        self._ready_to_move("base")
        c = self.client
        self._queued("base", self._call("omnibase.set_velocity", c.omnibase.set_velocity,
                                        float(vx), float(vy), float(wz)))

    def wait_until_idle(self, timeout: float) -> bool:
        c = self.client
        self._call("wait_on_motion_finish", c.wait_on_motion_finish, MOTION_SUBSYSTEMS,
                   timeout=float(timeout))
        if self._runstopped():
            self.stop()
            raise RunStopError("the run-stop was pressed during the motion", frozenset({"runstop"}))
        return not self.state().moving

    # ----------------------------------------------------------------- state
    def state(self) -> RobotState:
        self._pull()
        s = self.client.status
        eoa = s["end_of_arm"]
        wheels = [s["omnibase"][f"wheel_{i}"] for i in range(3)]
        pos: dict[str, float] = {
            "lift": float(s["lift"]["pos"]),
            "arm": float(s["arm"]["pos"]),
            "base": float(s["omnibase"]["x"]),
            "wrist_yaw": float(eoa["wrist_yaw"]["pos"]),
        }
        eff: dict[str, float] = {
            "lift": (float(s["lift"]["motor"]["effort_pct"]) - self._hold) / 100.0,
            "arm": float(s["arm"]["motor"]["effort_pct"]) / 100.0,
            "base": max((float(w.get("effort_pct", 0.0)) for w in wheels), key=abs) / 100.0,
            "wrist_yaw": float(eoa["wrist_yaw"].get("effort", 0.0)) / 100.0,
        }
        eoa_joints: dict[str, Any] = {"wrist_yaw": eoa["wrist_yaw"]}
        if self._tool is not None:
            tool = eoa[self._tool_name()]
            pos["gripper"] = float(tool["gripper_conversion"]["aperture_m"])
            eff["gripper"] = float(tool.get("effort", 0.0)) / 100.0
            eoa_joints["gripper"] = tool
        faults = set(self._latched)
        if s["power_periph"].get("runstop_event"):
            faults.add("runstop")
        motors = {"lift": [s["lift"]["motor"]], "arm": [s["arm"]["motor"]], "base": wheels}
        moving = False
        for j, ms in motors.items():
            for m in ms:
                if m.get("runstop_on"):
                    faults.add("runstop")
                if m.get("in_guarded_event"):
                    faults.add(f"{j}:guarded_contact")
                moving = moving or bool(m.get("is_moving"))
        for j in PRISMATIC:
            if any(s[j].get("in_collision_stop", {}).values()):
                faults.add(f"{j}:guarded_contact")
        for j, st in eoa_joints.items():
            if st.get("stall_overload"):
                faults.add(f"{j}:stall_overload")
            moving = moving or bool(st.get("is_moving"))
        faults |= trip_effort_limits(eff, self._limits, self._latched, lambda _j: self.stop())
        return RobotState(float(s["lift"].get("timestamp_pc") or 0.0), pos, eff,
                          frozenset(faults), moving)


def _import_client() -> Any:
    try:
        return importlib.import_module("stretch4_body.robot.robot_client")
    except ImportError as exc:
        raise DriverUnavailableError(
            f"stretch4 driver unavailable: the stretch4_body package cannot be imported ({exc}); "
            f"install it with `{INSTALL}` (package hello-robot-stretch4-body)") from exc
    except (Exception, SystemExit) as exc:
        raise DriverUnavailableError(
            f"stretch4 driver unavailable: importing stretch4_body failed "
            f"({type(exc).__name__}: {exc})") from exc


def _bind(fn: Callable[[str], Any], arg: str) -> Callable[[], Any]:
    return lambda: fn(arg)


def _quietly(fn: Callable[[], T], default: T) -> T:
    try:
        return fn()
    except (Exception, SystemExit) as exc:
        log.warning("RobotClient call failed: %s: %s", type(exc).__name__, exc)
        return default


def _disconnect(client: Any) -> None:
    """RobotClient.stop(): close the connection to the server (it does not stop motion)."""
    _quietly(client.stop, None)
