"""stretch4_body.robot.robot_client (double): the RobotClient and its subsystem clients.

Names and signatures are the real package's (2026.10.21); each call is logged in
``stretch4_body._fake.HW`` and motion commands wait for ``push_command()``, as on the robot.
"""

from __future__ import annotations

from stretch4_body import _fake
from stretch4_body.utils.tool_metadata import ToolMetadata, get_tool_metadata


class SubsystemClient:
    def __init__(self, name, client_id=None, parent=None, ip_address=None):
        self.name = name
        self.parent = parent
        self.subsystems = {}
        self._status = {}

    @property
    def status(self):
        return self._status

    def is_server_active(self):
        _fake.record("is_server_active")
        return _fake.HW.running

    def stop(self):
        _fake.record(f"{self.name}.stop")


class PowerPeriphClient(SubsystemClient):
    def __init__(self, parent=None):
        SubsystemClient.__init__(self, name="power_periph", parent=parent)

    def clear_runstop(self):
        _fake.queue("power_periph.clear_runstop")

    def trigger_runstop(self):
        _fake.queue("power_periph.trigger_runstop")

    def is_runstopped(self):
        return self.parent.status["power_periph"]["runstop_event"]


class OmniBaseClient(SubsystemClient):
    def __init__(self, parent=None):
        SubsystemClient.__init__(self, name="omnibase", parent=parent)

    def translate_by(self, x_m, y_m, v_m=None, a_m=None):
        _fake.queue("omnibase.translate_by", x_m, y_m, v_m=v_m, a_m=a_m)

    def rotate_by(self, w_r, v_r=None, a_r=None):
        _fake.queue("omnibase.rotate_by", w_r, v_r=v_r, a_r=a_r)

    def set_velocity(self, vx_m, vy_m, w_r, a_m=None, a_r=None, stiffness=1.0):
        _fake.queue("omnibase.set_velocity", vx_m, vy_m, w_r, a_m=a_m, a_r=a_r)

    def hard_stop(self):
        _fake.queue("omnibase.hard_stop")

    def set_guarded_contact_sensitivity(self, mode_name=None):
        _fake.queue("omnibase.set_guarded_contact_sensitivity", mode_name)


class PrismaticJointClient(SubsystemClient):
    def __init__(self, name, parent=None):
        SubsystemClient.__init__(self, name=name, parent=parent)

    def is_homed(self):
        return _fake.HW.homed

    def _move(self, what, x, **kw):
        if kw.get("req_calibration", True) and not self.is_homed():
            _fake.record(f"{self.name}.{what}", x, **kw)
            return False
        _fake.queue(f"{self.name}.{what}", x, **kw)
        return True

    def move_by(self, x_m, v_m=None, a_m=None, stiffness=None, req_calibration=True,
                contact_sensitivity_pos=None, contact_sensitivity_neg=None):
        return self._move("move_by", x_m, v_m=v_m, a_m=a_m, req_calibration=req_calibration)

    def set_velocity(self, v_m, a_m=None, stiffness=None, req_calibration=True,
                     contact_sensitivity_pos=None, contact_sensitivity_neg=None):
        return self._move("set_velocity", v_m, a_m=a_m, req_calibration=req_calibration)

    def move_to(self, x_m, v_m=None, a_m=None, stiffness=None, req_calibration=True,
                contact_sensitivity_pos=None, contact_sensitivity_neg=None):
        return self._move("move_to", x_m, v_m=v_m, a_m=a_m, req_calibration=req_calibration)

    def set_guarded_contact_sensitivity(self, mode_name=None):
        _fake.queue(f"{self.name}.set_guarded_contact_sensitivity", mode_name)


class LiftClient(PrismaticJointClient):
    def __init__(self, parent=None):
        PrismaticJointClient.__init__(self, name="lift", parent=parent)


class ArmClient(PrismaticJointClient):
    def __init__(self, parent=None):
        PrismaticJointClient.__init__(self, name="arm", parent=parent)


class WristJointClient(SubsystemClient):
    def __init__(self, joint_name, parent=None, ip_address=None):
        self.joint_name = joint_name
        SubsystemClient.__init__(self, name=joint_name, parent=parent, ip_address=ip_address)


class ToolJointClient(WristJointClient):
    def __init__(self, metadata: ToolMetadata, parent=None, ip_address=None):
        WristJointClient.__init__(self, joint_name=metadata.tool_name, parent=parent,
                                  ip_address=ip_address)
        self.tool_metadata = metadata


class EndOfArmClient(SubsystemClient):
    def __init__(self, name="end_of_arm", parent=None):
        SubsystemClient.__init__(self, name=name, parent=parent)
        self.joints = ["wrist_yaw", _fake.HW.tool]
        self.wrist_yaw = WristJointClient("wrist_yaw", parent=self)
        if _fake.HW.tool == "stretch_gripper":
            self.gripper = ToolJointClient(get_tool_metadata("stretch_gripper"), parent=self)

    def _move(self, what, joint, x_r, v_r, a_r):
        if joint not in self.joints:
            raise ValueError(f"Joint {joint} not found in end of arm tool.")
        if not _fake.HW.homed:
            _fake.record(f"end_of_arm.{what}", joint, x_r, v_r, a_r)
            return False
        _fake.queue(f"end_of_arm.{what}", joint, x_r, v_r, a_r)
        return True

    def move_by(self, joint, x_r, v_r=None, a_r=None):
        return self._move("move_by", joint, x_r, v_r, a_r)

    def move_to(self, joint, x_r, v_r=None, a_r=None):
        return self._move("move_to", joint, x_r, v_r, a_r)

    def quick_stop(self, joint):
        _fake.queue("end_of_arm.quick_stop", joint)

    def is_homed(self, joint=None):
        return _fake.HW.homed


class RobotClient(SubsystemClient):
    def __init__(self, client_id=None, ip_address=None):
        _fake.record("RobotClient", client_id=client_id, ip_address=ip_address)
        if _fake.HW.init_error is not None:
            raise _fake.HW.init_error
        SubsystemClient.__init__(self, name="robot", client_id=client_id, parent=None,
                                 ip_address=ip_address)
        self.power_periph = PowerPeriphClient(parent=self)
        self.lift = LiftClient(parent=self)
        self.arm = ArmClient(parent=self)
        self.omnibase = OmniBaseClient(parent=self)
        self.base = self.omnibase
        self.end_of_arm = EndOfArmClient(parent=self)
        self.subsystems = {"power_periph": self.power_periph, "lift": self.lift, "arm": self.arm,
                           "omnibase": self.omnibase, "end_of_arm": self.end_of_arm}
        self.connected_ok = False
        self.robot_params = {"lift": {"range_m": [0.0, 1.20]}, "arm": {"range_m": [0.0, 0.55]},
                             "wrist_yaw": {"range_deg": [-65, 245]}}

    def startup(self, *, verbose=True, allow_different_user_connection=False,
                block_timeout_s=None):
        _fake.record("startup", block_timeout_s=block_timeout_s)
        self.connected_ok = _fake.HW.running and _fake.HW.startup_ok
        if self.connected_ok:
            self.pull_status()
        return self.connected_ok

    def stop(self):
        _fake.record("stop")
        self.connected_ok = False

    def is_server_active(self):
        _fake.record("is_server_active")
        return _fake.HW.running

    def pull_status(self, blocking=True):
        _fake.record("pull_status", blocking=blocking)
        if not _fake.HW.running:
            return False
        self._status = _fake.HW.status()
        for k, s in self.subsystems.items():
            s._status = self._status.get(k, {})
        return True

    def push_command(self, ignore_control_lock=False, priority=0):
        _fake.record("push_command")
        _fake.HW.pushed.append(list(_fake.HW.queued))
        _fake.HW.queued.clear()
        return True

    def is_homed(self):
        return _fake.HW.homed

    def home(self, do_push=True, wait_on_completion=True, timeout=60, do_pull=True):
        _fake.record("home")
        _fake.HW.homed = True

    def is_runstopped(self):
        return self.power_periph.is_runstopped()

    def is_moving(self):
        return _fake.HW.moving

    def wait_on_motion_finish(self, subsystem_names, timeout=15.0, wait_on_motion_start=True):
        _fake.record("wait_on_motion_finish", list(subsystem_names), timeout=timeout)
        _fake.HW.moving = False

    def set_guarded_contact_sensitivity(self, mode_name=None):
        _fake.record("set_guarded_contact_sensitivity", mode_name)

    def get_guarded_contact_modes(self):
        return ["off", "default", "high_sensitivity_nav", "high_sensitivity_manipulation",
                "strong_manipulation"]
