# ruff: noqa: UP031 - mirrors stretch_body's own names and style
"""The mobile base: incremental translate/rotate, velocity modes, odometry in its status."""

from __future__ import annotations

import math
import sys
import time
from typing import Any

from stretch_body import _fake
from stretch_body.stepper import Stepper


def _check_deprecated(method, contact_thresh_N):
    if contact_thresh_N is not None:
        print('Deprecated contact_thresh_N passed to base.%s. Use contact_thresh (effort_pct).'
              % method)
        sys.exit(1)


class Base:
    """API to the Stretch mobile base (fake)."""

    def __init__(self):
        self.name = 'base'
        self.left_wheel = Stepper(usb='/dev/hello-motor-left-wheel')
        self.right_wheel = Stepper(usb='/dev/hello-motor-right-wheel')
        self.status = {'timestamp_pc': 0.0, 'x': 0.0, 'y': 0.0, 'theta': 0.0, 'x_vel': 0.0,
                       'y_vel': 0.0, 'theta_vel': 0.0, 'pose_time_s': 0.0, 'effort': [0.0, 0.0],
                       'left_wheel': self.left_wheel.status, 'right_wheel': self.right_wheel.status,
                       'translation_force': 0, 'rotation_torque': 0}
        self.params: dict[str, Any] = {
            'motion': {'default': {'vel_m': 0.12, 'accel_m': 0.12},
                       'max': {'vel_m': 0.3, 'accel_m': 0.3}},
            'sentry_max_velocity': {'limit_vel_m': 0.1, 'limit_accel_m': 0.1},
            'contact_models': {'effort_pct': {'contact_thresh_translate_default': 60.0,
                                              'contact_thresh_rotate_default': 60.0,
                                              'contact_thresh_translate_max': 100.0,
                                              'contact_thresh_rotate_max': 100.0}}}
        self._pending = []

    def startup(self, threaded=True):
        return self.left_wheel.startup() and self.right_wheel.startup()

    def stop(self):
        _fake.record('base.stop')
        self.left_wheel.stop()
        self.right_wheel.stop()

    def pull_status(self):
        self.status['timestamp_pc'] = time.time()

    def push_command(self):
        _fake.record('base.push_command')
        pending, self._pending = self._pending, []
        if self.left_wheel.status['runstop_on']:
            return
        for kind, value in pending:
            if kind == 'translate':
                self.status['x'] += value * math.cos(self.status['theta'])
                self.status['y'] += value * math.sin(self.status['theta'])
            elif kind == 'rotate':
                self.status['theta'] += value
            else:
                self.status['x_vel'] = value
                moving = int(value != 0.0)
                for w in (self.left_wheel, self.right_wheel):
                    w.status['is_moving'] = moving
                    w.status['is_mg_moving'] = moving

    def translate_by(self, x_m, v_m=None, a_m=None, stiffness=None, contact_thresh_N=None,
                     contact_thresh=None):
        _fake.record('base.translate_by', x_m, v_m=v_m, a_m=a_m, stiffness=stiffness,
                     contact_thresh=contact_thresh)
        _check_deprecated('translate_by', contact_thresh_N)
        self._pending.append(('translate', x_m))

    def rotate_by(self, x_r, v_r=None, a_r=None, stiffness=None, contact_thresh_N=None,
                  contact_thresh=None):
        _fake.record('base.rotate_by', x_r, v_r=v_r, a_r=a_r, stiffness=stiffness,
                     contact_thresh=contact_thresh)
        _check_deprecated('rotate_by', contact_thresh_N)
        self._pending.append(('rotate', x_r))

    def set_translate_velocity(self, v_m, a_m=None, stiffness=None, contact_thresh_N=None,
                               contact_thresh=None):
        _fake.record('base.set_translate_velocity', v_m, a_m=a_m, stiffness=stiffness,
                     contact_thresh=contact_thresh)
        _check_deprecated('set_translate_velocity', contact_thresh_N)
        vmax = self.params['motion']['max']['vel_m']
        self._pending.append(('vel', min(max(v_m, -vmax), vmax)))

    def set_rotational_velocity(self, v_r, a_r=None, stiffness=None, contact_thresh_N=None,
                                contact_thresh=None):
        _fake.record('base.set_rotational_velocity', v_r, a_r=a_r, stiffness=stiffness,
                     contact_thresh=contact_thresh)
        _check_deprecated('set_rotational_velocity', contact_thresh_N)

    def set_velocity(self, v_m, w_r, a=None, stiffness=None, contact_thresh_N=None,
                     contact_thresh=None):
        _fake.record('base.set_velocity', v_m, w_r, a=a, stiffness=stiffness,
                     contact_thresh=contact_thresh)
        _check_deprecated('set_velocity', contact_thresh_N)
        self._pending.append(('vel', v_m))

    def wait_until_at_setpoint(self, timeout=15.0):
        return True

    def wait_while_is_moving(self, timeout=15.0, use_motion_generator=True):
        return (self.left_wheel.wait_while_is_moving(timeout, use_motion_generator)
                and self.right_wheel.wait_while_is_moving(timeout, use_motion_generator))
