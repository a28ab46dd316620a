# ruff: noqa: RUF012 - mirrors stretch_body's own names and style
"""The Stretch gripper: positions in percent (-100 closed/squeezing, 0 tips touching, + open)."""

from __future__ import annotations

from stretch_body import _fake
from stretch_body.dynamixel_hello_XL430 import DynamixelHelloXL430
from stretch_body.gripper_conversion import GripperConversion


class StretchGripper(DynamixelHelloXL430):
    """API to the Stretch gripper (fake). ``pct_max_open`` depends on the model."""

    PCT_MAX_OPEN = {'RE1V0': 54.0, 'RE2V0': 54.0, 'SE3': 178.0}

    def __init__(self, chain=None, usb=None, name='stretch_gripper'):
        DynamixelHelloXL430.__init__(self, name, chain, usb)
        from stretch_body.robot_params import MODEL_NAME

        self.status['pos_pct'] = 0.0
        self.pct_max_open = self.PCT_MAX_OPEN.get(MODEL_NAME, 178.0)
        self.poses = {'zero': 0, 'open': self.pct_max_open, 'close': -100}
        self.params['gripper_conversion'] = {'finger_length_m': 0.171, 'open_aperture_m': 0.09,
                                             'closed_aperture_m': 0.0, 'open_robotis': 70.0,
                                             'closed_robotis': 0.0}
        self.gripper_conversion = GripperConversion(self.params['gripper_conversion'])
        self.status['gripper_conversion'] = self.gripper_conversion.get_status(self.status)

    def _set_pct(self, pct):
        if self.chain is not None and self.chain.runstop():
            return
        self.status['pos_pct'] = min(max(pct, -100.0), self.pct_max_open)
        self.status['gripper_conversion'] = self.gripper_conversion.get_status(self.status)

    def move_to(self, pct, v_r=None, a_r=None):
        _fake.record('stretch_gripper.move_to', pct, v_r=v_r, a_r=a_r)
        self._set_pct(pct)

    def move_by(self, delta_pct, v_r=None, a_r=None):
        _fake.record('stretch_gripper.move_by', delta_pct, v_r=v_r, a_r=a_r)
        self._set_pct(self.status['pos_pct'] + delta_pct)

    def pose(self, p, v_r=None, a_r=None):
        self.move_to(self.poses[p], v_r, a_r)


class StretchGripper3(StretchGripper):
    def __init__(self, chain=None, usb=None):
        StretchGripper.__init__(self, chain, usb, 'stretch_gripper')
