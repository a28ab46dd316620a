# ruff: noqa: UP031 - mirrors stretch_body's own names and style
"""The lift and the arm: positions in metres, contact thresholds in effort percent."""

from __future__ import annotations

import sys
import time
from typing import Any

from stretch_body import _fake
from stretch_body.stepper import Stepper


def _check_deprecated(name, method, pos_n, neg_n):
    if pos_n is not None or neg_n is not None:
        print('Deprecated contact_thresh_pos_N / contact_thresh_neg_N passed to %s.%s. '
              'Use contact_thresh_pos / contact_thresh_neg (effort_pct).' % (name, method))
        sys.exit(1)


class PrismaticJoint:
    """API to the Stretch prismatic joints (fake)."""

    RANGE_M = (0.0, 1.0)
    MAX_VEL_M = 0.15
    I_FEEDFORWARD = 0.0
    CONTACT_THRESH_DEFAULT = (-45.0, 45.0)

    def __init__(self, name, usb=None):
        self.name = name
        self.motor = Stepper(usb='/dev/hello-motor-' + name, name='hello-motor-' + name)
        self.status = {'timestamp_pc': 0.0, 'pos': 0.0, 'vel': 0.0, 'force': 0.0,
                       'motor': self.motor.status}
        lo, hi = self.RANGE_M
        effort_pct = {'contact_thresh_default': list(self.CONTACT_THRESH_DEFAULT),
                      'contact_thresh_max': [-100.0, 100.0]}
        self.params: dict[str, Any] = {'range_m': [lo, hi],
                                       'motion': {'default': {'vel_m': 0.1, 'accel_m': 0.2},
                                                  'max': {'vel_m': self.MAX_VEL_M,
                                                          'accel_m': 0.3}},
                                       'contact_models': {'effort_pct': effort_pct},
                                       'i_feedforward': self.I_FEEDFORWARD}
        self.soft_motion_limits: dict[str, list[Any]] = {
            'collision': [None, None], 'user': [None, None], 'hard': [lo, hi], 'current': [lo, hi]}
        self.i_feedforward = self.I_FEEDFORWARD
        self.motor.status['effort_pct'] = self.motor.current_to_effort_pct(self.i_feedforward)
        self.motor.status['pos_calibrated'] = int(_fake.HW.homed)
        self.status['pos'] = 0.5 * (lo + hi) if _fake.HW.homed else 0.0
        self._pending = None

    def startup(self, threaded=True):
        return self.motor.startup(threaded=False)

    def stop(self):
        _fake.record(self.name + '.stop')
        self.motor.stop()

    def pull_status(self):
        self.status['timestamp_pc'] = time.time()

    def push_command(self):
        _fake.record(self.name + '.push_command')
        if self._pending is None:
            return
        kind, value = self._pending
        self._pending = None
        if self.motor.status['runstop_on']:
            return
        lo, hi = self.soft_motion_limits['current']
        if kind == 'pos':
            self.status['pos'] = min(max(value, lo), hi)
            self.status['vel'] = 0.0
        elif kind == 'incr':
            self.status['pos'] = min(max(self.status['pos'] + value, lo), hi)
            self.status['vel'] = 0.0
        else:
            self.status['vel'] = value
            moving = int(value != 0.0)
            self.motor.status['is_moving'] = moving
            self.motor.status['is_mg_moving'] = moving

    def get_soft_motion_limits(self):
        return self.soft_motion_limits['current']

    def set_velocity(self, v_m, a_m=None, stiffness=None, contact_thresh_pos_N=None,
                     contact_thresh_neg_N=None, req_calibration=True, contact_thresh_pos=None,
                     contact_thresh_neg=None):
        _fake.record(self.name + '.set_velocity', v_m, a_m=a_m, stiffness=stiffness,
                     req_calibration=req_calibration, contact_thresh_pos=contact_thresh_pos,
                     contact_thresh_neg=contact_thresh_neg)
        _check_deprecated(self.name, 'set_velocity', contact_thresh_pos_N, contact_thresh_neg_N)
        if req_calibration and not self.motor.status['pos_calibrated']:
            return
        vmax = self.params['motion']['max']['vel_m']
        self._pending = ('vel', min(max(v_m, -vmax), vmax))

    def move_to(self, x_m, v_m=None, a_m=None, stiffness=None, contact_thresh_pos_N=None,
                contact_thresh_neg_N=None, req_calibration=True, contact_thresh_pos=None,
                contact_thresh_neg=None):
        _fake.record(self.name + '.move_to', x_m, v_m=v_m, a_m=a_m, stiffness=stiffness,
                     req_calibration=req_calibration, contact_thresh_pos=contact_thresh_pos,
                     contact_thresh_neg=contact_thresh_neg)
        _check_deprecated(self.name, 'move_to', contact_thresh_pos_N, contact_thresh_neg_N)
        if req_calibration and not self.motor.status['pos_calibrated']:
            return
        self._pending = ('pos', x_m)

    def move_by(self, x_m, v_m=None, a_m=None, stiffness=None, contact_thresh_pos_N=None,
                contact_thresh_neg_N=None, req_calibration=True, contact_thresh_pos=None,
                contact_thresh_neg=None):
        _fake.record(self.name + '.move_by', x_m, v_m=v_m, a_m=a_m, stiffness=stiffness,
                     req_calibration=req_calibration, contact_thresh_pos=contact_thresh_pos,
                     contact_thresh_neg=contact_thresh_neg)
        _check_deprecated(self.name, 'move_by', contact_thresh_pos_N, contact_thresh_neg_N)
        if req_calibration and not self.motor.status['pos_calibrated']:
            return
        self._pending = ('incr', x_m)

    def wait_until_at_setpoint(self, timeout=15.0):
        return True

    def wait_while_is_moving(self, timeout=15.0, use_motion_generator=True):
        return self.motor.wait_while_is_moving(timeout=timeout,
                                               use_motion_generator=use_motion_generator)

    def home(self, end_pos=None, to_positive_stop=None, measuring=False):
        _fake.record(self.name + '.home')
        self.motor.status['pos_calibrated'] = 1
        self.status['pos'] = self.params['range_m'][0]
