"""stretch_body's linear gripper model: robotis percent <-> aperture (m)."""

from __future__ import annotations


class GripperConversion:
    def __init__(self, params):
        self.finger_length_m = params['finger_length_m']
        self.open_aperture_m = params['open_aperture_m']
        self.closed_aperture_m = params['closed_aperture_m']
        self.open_robotis = params['open_robotis']
        self.closed_robotis = params['closed_robotis']
        self.robotis_to_aperture_slope = ((self.open_aperture_m - self.closed_aperture_m)
                                          / (self.open_robotis - self.closed_robotis))

    def robotis_to_aperture(self, robotis_in):
        return (self.robotis_to_aperture_slope * (robotis_in - self.closed_robotis)
                + self.closed_aperture_m)

    def aperture_to_robotis(self, aperture_m):
        return ((aperture_m - self.closed_aperture_m) / self.robotis_to_aperture_slope
                + self.closed_robotis)

    def get_status(self, gripper_status):
        aperture_m = self.robotis_to_aperture(gripper_status['pos_pct'])
        return {'aperture_m': aperture_m, 'finger_rad': (aperture_m / 2.0) / self.finger_length_m,
                'finger_effort': gripper_status['effort'],
                'finger_vel': (self.robotis_to_aperture_slope * gripper_status['vel']) / 2.0}
