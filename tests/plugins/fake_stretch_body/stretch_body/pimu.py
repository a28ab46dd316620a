"""The power and IMU board: run-stop state and safety events."""

from __future__ import annotations

from stretch_body import _fake


class Pimu:
    """API to the Stretch power/IMU board (fake)."""

    def __init__(self):
        self.name = 'pimu'
        self.status = {'voltage': 12.5, 'current': 2.0, 'temp': 30.0, 'cpu_temp': 40.0,
                       'cliff_range': [0, 0, 0, 0], 'frame_id': 0, 'timestamp': 0,
                       'at_cliff': [False, False, False, False], 'runstop_event': _fake.HW.runstop,
                       'bump_event_cnt': 0, 'cliff_event': False, 'fan_on': False,
                       'buzzer_on': False, 'low_voltage_alert': False,
                       'high_current_alert': False, 'over_tilt_alert': False,
                       'charger_connected': False, 'boot_detected': False,
                       'imu': {'ax': 0, 'ay': 0, 'az': 0, 'gx': 0, 'gy': 0, 'gz': 0,
                               'mx': 0, 'my': 0, 'mz': 0, 'roll': 0, 'pitch': 0, 'heading': 0,
                               'timestamp': 0, 'qw': 1, 'qx': 0, 'qy': 0, 'qz': 0,
                               'bump': 0},
                       'debug': 0, 'state': 0, 'trace_on': 0, 'motor_sync_rate': 0,
                       'motor_sync_cnt': 0, 'motor_sync_queues': 0, 'motor_sync_drop': 0}
        self.hw_valid = False

    def startup(self, threaded=True):
        self.hw_valid = True
        return True

    def stop(self):
        _fake.record('pimu.stop')
        self.hw_valid = False

    def pull_status(self):
        pass

    def push_command(self):
        pass

    def runstop_event_reset(self):
        _fake.record('pimu.runstop_event_reset')

    def runstop_event_trigger(self):
        _fake.record('pimu.runstop_event_trigger')

    def trigger_beep(self):
        _fake.record('pimu.trigger_beep')

    def trigger_motor_sync(self):
        pass
