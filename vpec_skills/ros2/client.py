"""The other side of :class:`~vpec_skills.ros2.node.SkillNode`: call its skills, follow them.

For scripts, tests and ``vpec ros2 call``, where no ROS command line is installed (the rclpy
wheels bring none)::

    client = SkillClient("/vpec")
    ok, message = client.call("make_contact")       # "make_contact started (run 1)"
    doc = client.wait_done(run_of(message))          # the status document once it has ended
"""

from __future__ import annotations

import contextlib
import json
import re
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from vpec_skills.errors import VpecError
from vpec_skills.ros2 import missing

try:
    import rclpy.node
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from sensor_msgs.msg import Image
    from std_msgs.msg import Bool, Float32, String
    from std_srvs.srv import Trigger
except ImportError as exc:  # pragma: no cover - depends on the environment
    raise missing(exc) from exc

from vpec_skills.ros2.node import IMAGE_DEPTH, STATUS_QOS

_RUN = re.compile(r"\(run (\d+)\)")


def run_of(message: str) -> int | None:
    """The run number a start's reply names (``"make_contact started (run 3)"`` -> 3)."""
    m = _RUN.search(message)
    return int(m.group(1)) if m else None


def pressure_of(msg: Any) -> np.ndarray[Any, Any]:
    """A ``~/pressure/image`` message as an H x W float32 array (Pa)."""
    if msg.encoding != "32FC1":
        raise VpecError(f"a pressure image is 32FC1, this one is {msg.encoding}")
    rows = np.frombuffer(bytes(msg.data), dtype="<f4" if not msg.is_bigendian else ">f4")
    return rows.reshape(msg.height, msg.step // 4)[:, : msg.width]


class SkillClient:
    """A ROS node that calls a :class:`~vpec_skills.ros2.node.SkillNode`'s services and keeps
    what its topics say (its callbacks run in a thread of its own).

    Args:
        target: the skill node's full name (``/vpec``).
        name: this node's name.
        context: the rclpy context (default the global one, after ``rclpy.init()``).
        images: also subscribe to ``~/pressure/image`` (big messages: only when needed).
    """

    def __init__(self, target: str = "/vpec", name: str = "vpec_client", context: Any = None,
                 images: bool = False) -> None:
        self.target = target.rstrip("/")
        self.node = rclpy.node.Node(name, context=context)
        self.statuses: list[dict[str, Any]] = []
        self.force: float | None = None
        self.contact: bool | None = None
        self.pressure: np.ndarray[Any, Any] | None = None
        self.pressure_count = 0
        self._cond = threading.Condition()
        self._clients: dict[str, Any] = {}
        n = self.node
        n.create_subscription(String, f"{self.target}/skill/status", self._on_status, STATUS_QOS)
        n.create_subscription(Float32, f"{self.target}/force", self._on_force, 10)
        n.create_subscription(Bool, f"{self.target}/contact", self._on_contact, 10)
        if images:
            n.create_subscription(Image, f"{self.target}/pressure/image", self._on_pressure,
                                  IMAGE_DEPTH)
        self._executor = SingleThreadedExecutor(context=context)
        self._executor.add_node(n)
        self._thread = threading.Thread(target=self._spin, name="vpec-ros2-client", daemon=True)
        self._thread.start()

    def call(self, service: str, timeout: float = 30.0) -> tuple[bool, str]:
        """Call ``<target>/<service>`` (``std_srvs/Trigger``): the reply's success and message.

        Raises:
            VpecError: the service does not appear, or does not answer, within ``timeout`` s.
        """
        cli = self._clients.get(service)
        if cli is None:
            cli = self._clients[service] = self.node.create_client(
                Trigger, f"{self.target}/{service}"
            )
        if not cli.wait_for_service(timeout_sec=timeout):
            raise VpecError(f"no service {self.target}/{service} within {timeout:g} s "
                            "(is the node running, on this ROS_DOMAIN_ID?)")
        done = threading.Event()
        future = cli.call_async(Trigger.Request())
        future.add_done_callback(lambda _: done.set())
        if not done.wait(timeout):
            raise VpecError(f"{self.target}/{service} did not answer within {timeout:g} s")
        res = future.result()
        if res is None:
            raise VpecError(f"{self.target}/{service} failed: {future.exception()}")
        return bool(res.success), str(res.message)

    def wait_for(self, pred: Callable[[dict[str, Any]], bool], timeout: float) -> dict[str, Any]:
        """The first status document (latched ones included) for which ``pred`` holds.

        Raises:
            VpecError: none within ``timeout`` s.
        """
        with self._cond:
            found: list[dict[str, Any]] = []

            def seen() -> bool:
                found[:] = [d for d in self.statuses if pred(d)][:1]
                return bool(found)

            if not self._cond.wait_for(seen, timeout):
                last = self.statuses[-1] if self.statuses else None
                raise VpecError(f"no such status within {timeout:g} s; last: {last}")
            return found[0]

    def wait_done(self, run: int | None, timeout: float = 120.0) -> dict[str, Any]:
        """The status document of run ``run`` once it has ended (SUCCEEDED, FAILED or
        CANCELLED); ``None``: the next run to end."""
        terminal = ("SUCCEEDED", "FAILED", "CANCELLED")
        return self.wait_for(lambda d: d["status"] in terminal
                             and (run is None or d["run"] == run), timeout)

    def wait_pressure(self, count: int, timeout: float = 30.0) -> np.ndarray[Any, Any]:
        """The newest pressure image once ``count`` have arrived (``images=True``)."""
        with self._cond:
            if not self._cond.wait_for(lambda: self.pressure_count >= count, timeout):
                raise VpecError(f"{self.pressure_count} of {count} pressure images arrived "
                                f"within {timeout:g} s")
            assert self.pressure is not None
            return self.pressure

    def close(self) -> None:
        """Stop spinning and leave ROS."""
        self._executor.shutdown(timeout_sec=1.0)
        self._thread.join(timeout=2.0)
        with contextlib.suppress(Exception):
            self.node.destroy_node()

    def _spin(self) -> None:
        with contextlib.suppress(ExternalShutdownException):
            self._executor.spin()

    def _on_status(self, msg: Any) -> None:
        with self._cond:
            self.statuses.append(json.loads(msg.data))
            self._cond.notify_all()

    def _on_force(self, msg: Any) -> None:
        self.force = float(msg.data)

    def _on_contact(self, msg: Any) -> None:
        self.contact = bool(msg.data)

    def _on_pressure(self, msg: Any) -> None:
        arr = pressure_of(msg)
        with self._cond:
            self.pressure = arr
            self.pressure_count += 1
            self._cond.notify_all()
