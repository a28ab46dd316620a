from __future__ import annotations

from stretch_body.prismatic_joint import PrismaticJoint


class Lift(PrismaticJoint):
    """API to the Stretch lift (fake): 0 m down, about 1.1 m up."""

    RANGE_M = (0.0, 1.1)
    MAX_VEL_M = 0.15
    I_FEEDFORWARD = 1.2
    CONTACT_THRESH_DEFAULT = (-10.0, 69.0)

    def __init__(self, usb=None):
        PrismaticJoint.__init__(self, 'lift', usb)
