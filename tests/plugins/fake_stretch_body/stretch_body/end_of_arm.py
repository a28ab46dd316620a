"""The end of arm: a chain of Dynamixel joints addressed by name."""

from __future__ import annotations

from stretch_body import _fake
from stretch_body.stretch_gripper import StretchGripper3
from stretch_body.wrist_yaw import WristYaw


class EndOfArm:
    """API to the end-of-arm chain (fake): ``wrist_yaw`` (rad) and ``stretch_gripper`` (pct)."""

    def __init__(self, name='end_of_arm', usb=None):
        self.name = name
        self.motors = {}
        self.status = {}
        self._runstop = lambda: False
        for m in (WristYaw(chain=self), StretchGripper3(chain=self)):
            self.motors[m.name] = m
            self.status[m.name] = m.status
        self.joints = self.motors.keys()
        self.params = {'stow': {'wrist_yaw': 3.4, 'stretch_gripper': 0}}

    def runstop(self):
        return self._runstop()

    def startup(self, threaded=True):
        return all(m.startup() for m in self.motors.values())

    def stop(self):
        _fake.record('end_of_arm.stop')
        for m in self.motors.values():
            m.stop(close_port=False)

    def pull_status(self):
        pass

    def get_joint(self, joint_name):
        return self.motors.get(joint_name)

    def move_to(self, joint, x_r, v_r=None, a_r=None):
        _fake.record('end_of_arm.move_to', joint, x_r, v_r=v_r, a_r=a_r)
        self.motors[joint].move_to(x_r, v_r, a_r)

    def move_by(self, joint, x_r, v_r=None, a_r=None):
        _fake.record('end_of_arm.move_by', joint, x_r, v_r=v_r, a_r=a_r)
        self.motors[joint].move_by(x_r, v_r, a_r)

    def home(self, joint=None):
        _fake.record('end_of_arm.home', joint)

    def wait_until_at_setpoint(self, timeout=15.0, use_motion_generator=True):
        return True

    def is_tool_present(self, class_name):
        return class_name in ('StretchGripper', 'StretchGripper3')
