from __future__ import annotations

from stretch_body.prismatic_joint import PrismaticJoint


class Arm(PrismaticJoint):
    """API to the Stretch arm (fake): 0 m retracted, about 0.52 m out."""

    RANGE_M = (0.0, 0.52)
    MAX_VEL_M = 0.4
    CONTACT_THRESH_DEFAULT = (-55.0, 55.0)

    def __init__(self, usb=None):
        PrismaticJoint.__init__(self, 'arm', usb)
