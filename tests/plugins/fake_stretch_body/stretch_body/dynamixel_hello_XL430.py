# ruff: noqa: N999 - mirrors stretch_body's own names and style
"""A Dynamixel servo joint of the end of arm (wrist yaw, gripper): commands go out at once."""

from __future__ import annotations

import math
from typing import Any

from stretch_body import _fake


def dynamixel_status():
    """A Dynamixel status dict with stretch_body's keys."""
    return {'timestamp_pc': 0.0, 'comm_errors': 0, 'pos': 0.0, 'vel': 0.0, 'effort': 0.0,
            'temp': 30.0, 'shutdown': 0, 'hardware_error': 0, 'input_voltage_error': 0,
            'overheating_error': 0, 'motor_encoder_error': 0, 'electrical_shock_error': 0,
            'overload_error': 0, 'stalled': 0, 'stall_overload': 0, 'pos_ticks': 0,
            'vel_ticks': 0, 'effort_ticks': 0, 'trajectory_active': 0}


class DynamixelHelloXL430:
    """One Dynamixel joint (fake): positions in radians of the joint."""

    RANGE_RAD = (-math.pi, math.pi)

    def __init__(self, name, chain=None, usb=None):
        self.name = name
        self.chain = chain
        self.status = dynamixel_status()
        self.params: dict[str, Any] = {'req_calibration': 0, 'range_t': [0, 4095], 'zero_t': 2048,
                                       'flip_encoder_polarity': 0, 'gr': 1.0}
        self.is_calibrated = 1
        self.hw_valid = False

    def ticks_to_world_rad(self, t):
        lo, hi = self.RANGE_RAD
        return lo + (hi - lo) * (t - self.params['range_t'][0]) / (
            self.params['range_t'][1] - self.params['range_t'][0])

    def startup(self, threaded=True):
        self.hw_valid = True
        return True

    def stop(self, close_port=True):
        _fake.record(self.name + '.stop')
        self.hw_valid = False

    def pull_status(self, data=None):
        pass

    def _set(self, x_r):
        if self.chain is not None and self.chain.runstop():
            return
        lo, hi = sorted(self.ticks_to_world_rad(t) for t in self.params['range_t'])
        self.status['pos'] = min(max(x_r, lo), hi)

    def move_to(self, x_r, v_r=None, a_r=None):
        _fake.record(self.name + '.move_to', x_r, v_r=v_r, a_r=a_r)
        self._set(x_r)

    def move_by(self, x_r, v_r=None, a_r=None):
        _fake.record(self.name + '.move_by', x_r, v_r=v_r, a_r=a_r)
        self._set(self.status['pos'] + x_r)

    def wait_until_at_setpoint(self, timeout=15.0, use_motion_generator=True):
        return True

    def home(self, single_stop=False, move_to_zero=True, delay_at_stop=0.0):
        _fake.record(self.name + '.home')
