"""stretch4_body.utils.tool_metadata (double): a tool's units and ranges."""

from __future__ import annotations

APERTURE_OPEN_M = 0.150
COMMAND_OPEN = 100.0


class ToolMetadata:
    """The SG4-like gripper of the double: command 0 (closed) .. 100 (open, 0.15 m), linear."""

    @property
    def tool_name(self):
        return "stretch_gripper"

    @property
    def command_range(self):
        return (-100.0, COMMAND_OPEN)

    @property
    def aperture_range(self):
        return (0.0, APERTURE_OPEN_M)

    def aperture_to_command(self, aperture):
        return aperture / APERTURE_OPEN_M * COMMAND_OPEN

    def command_to_aperture(self, command):
        return max(0.0, command) / COMMAND_OPEN * APERTURE_OPEN_M


def get_tool_metadata(tool_name=None):
    return ToolMetadata()
