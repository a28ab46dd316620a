from __future__ import annotations

from stretch_body.dynamixel_hello_XL430 import DynamixelHelloXL430


class WristYaw(DynamixelHelloXL430):
    """API to the Stretch wrist yaw (fake): radians, about -1.39 .. 4.42."""

    RANGE_RAD = (-1.39, 4.42)

    def __init__(self, chain=None, usb=None):
        DynamixelHelloXL430.__init__(self, 'wrist_yaw', chain, usb)
