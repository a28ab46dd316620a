"""The ROS 2 node: the control loop publishes pressure and runs one skill at a time on request.

Topics (``~`` is the node's name): ``~/pressure/image`` (``sensor_msgs/Image``, 32FC1, Pa, one
value per camera pixel), ``~/pressure/overlay`` (``sensor_msgs/Image``, rgb8: the heat map on
the camera image), ``~/force`` (``std_msgs/Float32``, the filtered force, N), ``~/contact``
(``std_msgs/Bool``) and ``~/skill/status`` (``std_msgs/String``, one JSON document per change,
see :meth:`SkillNode.status_doc`; latched, so a late subscriber gets the last ones).

Services (``std_srvs/Trigger``): one ``~/<name>`` per :class:`SkillService`, which starts that
skill with the node's current ROS parameters ``<name>.<parameter>``, and ``~/cancel``.

The skill runs in the node's own control loop (:meth:`SkillNode.spin`, the calling thread); the
ROS callbacks run in a second thread and only hand requests to the loop, which answers them
between two frames. A start while a skill runs is refused with a message naming it. A running
skill keeps the parameters and the safety limits it started with: a planner that changes a
parameter, stops spinning or disappears changes nothing for it, and it ends by its own
success, failure, timeout or safety stop unless ``~/cancel`` is called. Node shutdown, ROS
shutdown and KeyboardInterrupt (Ctrl-C, or SIGTERM under ``vpec``) cancel it and stop the robot;
so does every way out of the skill itself (:class:`~vpec_skills.skills.Skill`).
"""

from __future__ import annotations

import contextlib
import json
import math
import queue
import re
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vpec_skills.errors import InvalidInputError, VpecError
from vpec_skills.ros2 import missing
from vpec_skills.skills.context import Observation, SkillContext
from vpec_skills.skills.result import Reason, Status
from vpec_skills.skills.safety import call_with_timeout
from vpec_skills.skills.skill import Skill
from vpec_skills.utils import jsonable

try:
    import rclpy.node
    from rclpy.duration import Duration
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import Image
    from std_msgs.msg import Bool, Float32, String
    from std_srvs.srv import Trigger
except ImportError as exc:  # pragma: no cover - depends on the environment
    raise missing(exc) from exc

ParamValue = bool | int | float | str
"""The types a skill's ROS parameter may have (its default's type is its ROS type)."""

STATUS_QOS = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
"""``~/skill/status``: reliable and latched (the last 10 documents reach a late subscriber)."""

ACK_TIMEOUT_S = 5.0
"""How long the node waits, on its way out, for its subscribers to acknowledge the last status
(the process may exit next, and a status still in flight would be lost)."""

IMAGE_DEPTH = 2
"""Queue depth of the image topics: a slow viewer gets the newest images, not a backlog."""

REPLY_TIMEOUT_S = 5.0
"""Wall-clock seconds a service call waits for the control loop to take its request."""

STOP_TIMEOUT_S = 1.0
"""Wall-clock seconds the node's own ``stop()`` at shutdown may take."""

_NAME = re.compile(r"[a-z][a-z0-9_]*")


def init_ros(context: Any = None, domain_id: int | None = None) -> None:
    """``rclpy.init`` without rclpy's own signal handlers: Ctrl-C and SIGTERM stay with the
    caller (``vpec`` raises KeyboardInterrupt in the control loop, which stops the robot)."""
    rclpy.init(context=context, domain_id=domain_id,
               signal_handler_options=SignalHandlerOptions.NO)


def shutdown_ros(context: Any = None) -> None:
    """Leave ROS (the context of :func:`init_ros`); harmless when it is already shut down."""
    rclpy.try_shutdown(context=context)


@dataclass(frozen=True)
class SkillService:
    """A skill offered as the service ``~/<name>``.

    Attributes:
        name: the service's name, and the prefix of its ROS parameters.
        parameters: parameter -> default, declared as ``<name>.<parameter>``; the default's
            type is the parameter's ROS type.
        build: a fresh skill from the parameters' current values (by parameter name, without
            the prefix) and the node's context; raises :class:`~vpec_skills.errors.VpecError`
            for values it cannot use.
    """

    name: str
    parameters: Mapping[str, ParamValue]
    build: Callable[[dict[str, Any], SkillContext], Skill[Any]]


@dataclass
class _Request:
    """A service call handed to the control loop, and the loop's answer."""

    skill: Skill[Any] | None
    done: threading.Event = field(default_factory=threading.Event)
    abandoned: bool = False
    ok: bool = False
    message: str = ""


def image_msg(array: np.ndarray[Any, Any], encoding: str, stamp: Any, frame_id: str) -> Any:
    """A ``sensor_msgs/Image`` holding ``array`` (H x W float32 for 32FC1, H x W x 3 uint8 for
    rgb8), little-endian, rows packed."""
    a = np.ascontiguousarray(array)
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(a.shape[0]), int(a.shape[1])
    msg.encoding = encoding
    msg.is_bigendian = 0
    msg.step = int(a.strides[0])
    msg.data = a.tobytes()
    return msg


def _coerce(name: str, default: ParamValue, value: Any) -> ParamValue:
    """``value`` as the type of ``default`` (an int for a float is fine), else a clear error."""
    kind = type(default)
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if type(value) is not kind:
        raise InvalidInputError(
            f"parameter {name} must be a {kind.__name__} (like {default!r}), got {value!r}"
        )
    return value  # type: ignore[no-any-return]


def _finite(value: Any) -> Any:
    """NaN and infinities as None: strict JSON readers (nlohmann's, JavaScript's) refuse them."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class SkillNode:
    """The skills and the pressure on ROS 2 (see the module doc).

    Args:
        ctx: the context the skills run on; the node steps it.
        skills: the skills to offer, one service each.
        name: the node's name (the ``~`` of its topics and services).
        namespace: the node's namespace.
        context: the rclpy context (default the global one, after ``rclpy.init()``).
        overrides: ``<skill>.<parameter>`` -> value, the parameters' values at start.
        rate: most control-loop steps per second (0: as fast as the camera delivers frames).
        frame_id: the images' frame id (default: the camera's name in each frame).
    """

    def __init__(
        self,
        ctx: SkillContext,
        skills: Sequence[SkillService],
        name: str = "vpec",
        namespace: str = "",
        context: Any = None,
        overrides: Mapping[str, Any] | None = None,
        rate: float = 0.0,
        frame_id: str | None = None,
    ) -> None:
        self.ctx = ctx
        self.rate = float(rate)
        self.frame_id = frame_id
        self.services: dict[str, SkillService] = {}
        for s in skills:
            if not _NAME.fullmatch(s.name) or s.name == "cancel" or s.name in self.services:
                raise InvalidInputError(
                    f"skill service name {s.name!r} must be new, not 'cancel', and lower case "
                    "letters, digits and underscores"
                )
            self.services[s.name] = s
        known = {f"{s.name}.{k}" for s in skills for k in s.parameters}
        unknown = sorted(set(overrides or {}) - known)
        if unknown:
            raise InvalidInputError(f"unknown parameter(s) {unknown}; parameters: {sorted(known)}")
        self.node = rclpy.node.Node(name, namespace=namespace, context=context)
        for s in skills:
            for key, default in s.parameters.items():
                full = f"{s.name}.{key}"
                value = _coerce(full, default, (overrides or {}).get(full, default))
                self.node.declare_parameter(full, value)
            self.node.create_service(Trigger, f"~/{s.name}", self._starter(s))
        self.node.create_service(Trigger, "~/cancel", self._on_cancel)
        self.image_pub = self.node.create_publisher(Image, "~/pressure/image", IMAGE_DEPTH)
        self.overlay_pub = self.node.create_publisher(Image, "~/pressure/overlay", IMAGE_DEPTH)
        self.force_pub = self.node.create_publisher(Float32, "~/force", 10)
        self.contact_pub = self.node.create_publisher(Bool, "~/contact", 10)
        self.status_pub = self.node.create_publisher(String, "~/skill/status", STATUS_QOS)
        self.skill: Skill[Any] | None = None
        self.run = 0
        self._requests: queue.Queue[_Request] = queue.Queue()
        self._lock = threading.Lock()
        self._status_key: tuple[Any, ...] | None = None
        self._vmax = 5000.0
        self._executor = SingleThreadedExecutor(context=context)
        self._executor.add_node(self.node)
        self._spinner: threading.Thread | None = None
        self._closed = False
        self._publish_status()

    def parameters(self, service: str) -> dict[str, Any]:
        """The current values of a skill's parameters, by name without the prefix."""
        s = self.services[service]
        return {k: self.node.get_parameter(f"{s.name}.{k}").value for k in s.parameters}

    def status_doc(self) -> dict[str, Any]:
        """What ``~/skill/status`` carries: ``run`` (counts the skills started), ``skill``,
        ``phase``, ``status``, and once it has ended ``reason``, ``message`` and ``metrics``
        (while it runs, the metrics measured so far; a NaN or infinite one as null)."""
        s = self.skill
        if s is None:
            return {"run": self.run, "skill": None, "phase": "idle", "status": str(Status.IDLE),
                    "reason": None, "message": None, "metrics": {}}
        r = s.result
        return {
            "run": self.run,
            "skill": s.name,
            "phase": s.phase,
            "status": str(s.status),
            "reason": str(r.reason) if r is not None else None,
            "message": r.message if r is not None else None,
            "metrics": {k: _finite(v) for k, v in (r.metrics if r is not None
                                                   else s.metrics).items()},
        }

    @property
    def busy(self) -> str | None:
        """Why a start would be refused now (a skill runs), else None."""
        s = self.skill
        if s is not None and s.status is Status.RUNNING:
            return (f"{s.name} is running (run {self.run}, phase {s.phase}); "
                    "call ~/cancel first or wait for it to end")
        return None

    def spin(self, stop: threading.Event | None = None) -> None:
        """Run the control loop in this thread, the ROS callbacks in another, until ``stop`` is
        set or ROS shuts down; then (and on any exception) cancel the skill, stop the robot and
        close. KeyboardInterrupt cancels it ``INTERRUPTED`` and is re-raised; a step that ROS's
        shutdown cut short (its publishers destroyed under it) is the loop's end, not an
        error."""
        self._spinner = threading.Thread(target=self._spin_ros, name="vpec-ros2", daemon=True)
        self._spinner.start()
        reason = Reason.CANCELLED
        try:
            while not (stop is not None and stop.is_set()) and self.node.context.ok():
                t0 = time.monotonic()
                self.step()
                if self.rate > 0:
                    time.sleep(max(0.0, 1.0 / self.rate - (time.monotonic() - t0)))
        except KeyboardInterrupt:
            reason = Reason.INTERRUPTED
            raise
        except Exception:
            if self.node.context.ok():
                raise
            self.node.get_logger().info("ROS shut down during a step; stopping")
        finally:
            self.close(reason)

    def step(self) -> None:
        """One step of the control loop: answer the requests, tick the skill (or, with none
        running, read and estimate a frame), publish."""
        self._serve()
        skill = self.skill
        try:
            if skill is not None and skill.status is Status.RUNNING:
                skill.tick()
            else:
                self.ctx.step()
                self.ctx.flush()
                del self.ctx.trace[:]
        except VpecError as exc:
            self.node.get_logger().error(f"no frame: {exc}", throttle_duration_sec=5.0)
            time.sleep(0.1)
            return
        if self.ctx.last is not None:
            self.publish(self.ctx.last)
        self._publish_status()

    def publish(self, obs: Observation) -> None:
        """Publish one observation: force, contact, and the images to whoever subscribes."""
        self.force_pub.publish(Float32(data=float(obs.state.force)))
        self.contact_pub.publish(Bool(data=bool(obs.state.contact)))
        want_image = self.image_pub.get_subscription_count() > 0
        want_overlay = self.overlay_pub.get_subscription_count() > 0
        if not (want_image or want_overlay):
            return
        stamp = self.node.get_clock().now().to_msg()
        frame_id = self.frame_id or obs.frame.camera
        img = obs.frame.image
        pa = obs.pressure.pressure if obs.pressure is not None else None
        if want_image and pa is not None:
            self.image_pub.publish(image_msg(pa.astype("<f4"), "32FC1", stamp, frame_id))
        if want_overlay:
            from vpec_skills import viz

            est = pa if pa is not None else np.zeros(img.shape[:2])
            self._vmax = max(self._vmax, float(np.nanmax(est)) if est.size else 0.0)
            heat = viz.overlay(img, est, alpha=0.85, vmax_pa=self._vmax)
            self.overlay_pub.publish(image_msg(heat, "rgb8", stamp, frame_id))

    def close(self, reason: Reason = Reason.CANCELLED) -> None:
        """Cancel a running skill, stop the robot, publish the last status, leave ROS.

        :meth:`spin` calls it on its way out; call it yourself only from the loop's thread or
        after :meth:`spin` has returned. Idempotent.
        """
        if self._closed:
            return
        self._closed = True
        with self._lock:
            if self.skill is not None:
                self.skill.cancel(reason)
            with contextlib.suppress(Exception):
                call_with_timeout("stop()", self.ctx.driver.stop, STOP_TIMEOUT_S)
            while not self._requests.empty():
                req = self._requests.get_nowait()
                req.message = "the node is shutting down"
                req.done.set()
        with contextlib.suppress(Exception):
            self._publish_status()
            self.status_pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
        self._executor.shutdown(timeout_sec=1.0)
        if self._spinner is not None:
            self._spinner.join(timeout=2.0)
        with contextlib.suppress(Exception):
            self.node.destroy_node()

    def _spin_ros(self) -> None:
        with contextlib.suppress(ExternalShutdownException):
            self._executor.spin()

    def _serve(self) -> None:
        """Answer the service calls queued since the last step (in the loop's thread)."""
        while True:
            try:
                req = self._requests.get_nowait()
            except queue.Empty:
                return
            with self._lock:
                if not req.abandoned:
                    req.ok, req.message = (self._begin(req.skill) if req.skill is not None
                                           else self._cancel())
                req.done.set()

    def _begin(self, skill: Skill[Any]) -> tuple[bool, str]:
        busy = self.busy
        if busy:
            return False, busy
        del self.ctx.trace[:]
        self.run += 1
        self.skill = skill
        skill.start(self.ctx)
        self._publish_status()
        if skill.status is Status.RUNNING:
            return True, f"{skill.name} started (run {self.run})"
        r = skill.result
        why = f"{r.reason}: {r.message}" if r is not None else str(skill.status)
        return False, f"{skill.name} did not start (run {self.run}): {why}"

    def _cancel(self) -> tuple[bool, str]:
        s = self.skill
        if s is None or s.status is not Status.RUNNING:
            return True, "no skill was running"
        s.cancel()
        self._publish_status()
        return True, f"{s.name} cancelled (run {self.run}); the robot is stopped"

    def _handoff(self, skill: Skill[Any] | None, response: Any) -> Any:
        """Queue a request for the control loop and wait for its answer."""
        req = _Request(skill)
        self._requests.put(req)
        if not req.done.wait(REPLY_TIMEOUT_S):
            with self._lock:
                req.abandoned = not req.done.is_set()
            if req.abandoned:
                req.message = (f"the control loop did not take the request within "
                               f"{REPLY_TIMEOUT_S:g} s (is the camera delivering frames?)")
        response.success, response.message = req.ok, req.message
        return response

    def _starter(self, service: SkillService) -> Callable[[Any, Any], Any]:
        def on_start(request: Any, response: Any) -> Any:
            busy = self.busy
            if busy:
                response.success, response.message = False, busy
                return response
            try:
                skill = service.build(self.parameters(service.name), self.ctx)
            except VpecError as exc:
                response.success, response.message = False, f"{service.name}: {exc}"
                return response
            return self._handoff(skill, response)

        return on_start

    def _on_cancel(self, request: Any, response: Any) -> Any:
        return self._handoff(None, response)

    def _publish_status(self) -> None:
        s = self.skill
        key = (self.run, s.status if s is not None else None, s.phase if s is not None else None)
        if key == self._status_key:
            return
        self._status_key = key
        doc = json.dumps(self.status_doc(), default=jsonable)
        self.status_pub.publish(String(data=doc))

