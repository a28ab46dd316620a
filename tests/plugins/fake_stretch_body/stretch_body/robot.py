"""The Robot: devices, startup/stop, status, homing, push_command and wait_command (fake)."""

from __future__ import annotations

import copy
from typing import Any

import stretch_body.arm as arm
import stretch_body.base as base
import stretch_body.end_of_arm as end_of_arm
import stretch_body.lift as lift
import stretch_body.pimu as pimu
from stretch_body import _fake
from stretch_body.robot_params import RobotParams


class Robot:
    """API to the Stretch robot (fake)."""

    def __init__(self):
        if _fake.HW.robot_init_error is not None:
            raise _fake.HW.robot_init_error
        _fake.record('robot.__init__')
        self.name = 'robot'
        self.params = RobotParams.get_params()[1]['robot']
        self.pimu = pimu.Pimu()
        self.base = base.Base()
        self.lift = lift.Lift()
        self.arm = arm.Arm()
        self.head = None
        self.wacc = None
        self.end_of_arm = end_of_arm.EndOfArm()
        self.end_of_arm._runstop = lambda: bool(self.pimu.status['runstop_event'])
        self.status = {'pimu': self.pimu.status, 'base': self.base.status,
                       'lift': self.lift.status, 'arm': self.arm.status, 'head': {}, 'wacc': {},
                       'end_of_arm': self.end_of_arm.status}
        self.devices: dict[str, Any] = {'pimu': self.pimu, 'base': self.base, 'lift': self.lift,
                                        'arm': self.arm, 'end_of_arm': self.end_of_arm}
        self._steppers = [self.lift.motor, self.arm.motor, self.base.left_wheel,
                          self.base.right_wheel]
        self.set_runstop(bool(_fake.HW.runstop))

    def set_runstop(self, on):
        """Test-only: press (True) or release the run-stop button."""
        self.pimu.status['runstop_event'] = bool(on)
        for m in self._steppers:
            m.status['runstop_on'] = int(bool(on))

    def startup(self, start_non_dxl_thread=True, start_dxl_thread=True,
                start_sys_mon_thread=True):
        _fake.record('robot.startup')
        if not _fake.HW.startup_ok:
            print('Another process is already using Stretch. Try running '
                  '"stretch_free_robot_process.py"')
            return False
        for d in self.devices.values():
            d.startup()
        return True

    def stop(self):
        _fake.record('robot.stop')
        for d in self.devices.values():
            d.stop()

    def get_status(self):
        return copy.deepcopy(self.status)

    def push_command(self):
        _fake.record('robot.push_command')
        self.base.push_command()
        self.arm.push_command()
        self.lift.push_command()
        self.pimu.push_command()

    def is_homed(self):
        return bool(self.lift.motor.status['pos_calibrated']
                    and self.arm.motor.status['pos_calibrated'])

    def is_calibrated(self):
        return self.is_homed()

    def home(self):
        _fake.record('robot.home')
        self.lift.home()
        self.arm.home()
        self.end_of_arm.home()
        self.pimu.trigger_beep()
        self.push_command()

    def stow(self):
        _fake.record('robot.stow')

    def wait_command(self, timeout=15.0, use_motion_generator=True):
        _fake.record('robot.wait_command', timeout=timeout)
        return (self.base.wait_while_is_moving(timeout, use_motion_generator)
                and self.arm.wait_while_is_moving(timeout, use_motion_generator)
                and self.lift.wait_while_is_moving(timeout, use_motion_generator)
                and self.end_of_arm.wait_until_at_setpoint(timeout))
