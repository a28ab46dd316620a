"""The stepper motor board (lift, arm and each base wheel): its status dict and queued commands."""

from __future__ import annotations

from stretch_body import _fake


def stepper_status():
    """A stepper status dict with stretch_body's keys."""
    return {'mode': 0, 'effort_ticks': 0, 'effort_pct': 0.0, 'current': 0.0, 'pos': 0.0, 'vel': 0.0,
            'err': 0, 'diag': 0, 'timestamp': 0, 'debug': 0, 'guarded_event': 0,
            'pos_calibrated': 0, 'runstop_on': 0, 'near_pos_setpoint': 1, 'near_vel_setpoint': 1,
            'is_moving': 0, 'is_moving_filtered': 0, 'at_current_limit': 0,
            'is_mg_accelerating': 0, 'is_mg_moving': 0, 'calibration_rcvd': 1,
            'in_guarded_event': 0, 'in_safety_event': 0, 'waiting_on_sync': 0, 'in_sync_mode': 0,
            'trace_on': 0, 'ctrl_cycle_cnt': 0, 'voltage': 12.0,
            'waypoint_traj': {'state': 'idle', 'setpoint': None, 'segment_id': 0}}


class Stepper:
    MODE_SAFETY = 0
    MODE_FREEWHEEL = 1
    MODE_HOLD = 2
    MODE_POS_PID = 3
    MODE_VEL_PID = 4
    MODE_POS_TRAJ = 5
    MODE_VEL_TRAJ = 6
    MODE_CURRENT = 7
    MODE_POS_TRAJ_INCR = 8

    def __init__(self, usb, name=None):
        self.usb = usb
        self.name = name or usb[5:]
        self.status = stepper_status()
        self.hw_valid = False
        self._command = None

    def startup(self, threaded=False):
        self.hw_valid = True
        return True

    def stop(self):
        _fake.record(self.name + '.stop')
        self.hw_valid = False

    def set_command(self, mode, x_des=None, v_des=None, a_des=None, i_des=None, stiffness=None,
                    i_feedforward=None, i_contact_pos=None, i_contact_neg=None):
        self._command = {'mode': mode, 'x_des': x_des, 'v_des': v_des}

    I_MAX_A = 4.0

    def current_to_effort_pct(self, i_A):
        return 100.0 * i_A / self.I_MAX_A

    def is_moving(self):
        return bool(self.status['is_moving'])

    def wait_while_is_moving(self, timeout=15.0, use_motion_generator=True):
        return not self.status['is_mg_moving' if use_motion_generator else 'is_moving_filtered']
