"""The ROS 2 face of the skills (extra ``ros2``): skills as services, pressure as topics.

:class:`~vpec_skills.ros2.node.SkillNode` publishes what the control loop sees and runs one
skill at a time on a service request; :class:`~vpec_skills.ros2.client.SkillClient` is the
other side, for scripts and tests. ``vpec ros2 node`` and ``vpec ros2 call`` are the commands.
Only standard message types are used (``sensor_msgs``, ``std_msgs``, ``std_srvs``), since custom
interfaces need a ROS build system that pip cannot provide.

Importing this package imports no rclpy; importing :mod:`~vpec_skills.ros2.node` or
:mod:`~vpec_skills.ros2.client` without it raises
:class:`~vpec_skills.errors.BackendUnavailableError` naming the extra (:data:`INSTALL`). See
docs/ros2.md.
"""

from __future__ import annotations

from vpec_skills.errors import BackendUnavailableError

INSTALL = (
    "pip install 'vpec-skills[ros2]' (the rclpy, std_msgs, std_srvs and sensor_msgs wheels), or "
    "source a ROS 2 installation whose Python is 3.11 or newer"
)
"""How to get rclpy, for the error a missing one raises."""


def missing(exc: ImportError) -> BackendUnavailableError:
    """The error for an rclpy (or message package) that does not import."""
    return BackendUnavailableError(f"the ROS 2 face needs rclpy and the standard message "
                                   f"packages, which do not import ({exc}): {INSTALL}")
