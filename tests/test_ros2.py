"""Tests of the ROS 2 face (vpec_skills.ros2 and ``vpec ros2``): a skill node on the fake rig and
a second ROS node calling it, in the same process, on a ROS domain of this run's own (localhost
only). Skipped where rclpy is not installed (the ``ros2`` extra), except the checks that the
core needs no rclpy."""

from __future__ import annotations

import importlib.util
import math
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from killing import spawn_vpec

from vpec_skills.errors import InvalidInputError
from vpec_skills.skills import Observation, Outcome, Skill, Status, succeed

HAVE_RCLPY = importlib.util.find_spec("rclpy") is not None
needs_rclpy = pytest.mark.skipif(
    not HAVE_RCLPY, reason="rclpy is not installed: pip install 'vpec-skills[ros2]'"
)
DOMAIN_ID = 1 + os.getpid() % 100
"""This run's ROS domain: parallel runs on one machine do not see each other's nodes."""

BLOCK_ROS = """
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("rclpy", "std_msgs", "std_srvs", "sensor_msgs"):
            raise ImportError(f"No module named {name!r} (blocked by the test)")
sys.meta_path.insert(0, Block())
"""


def _python(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", BLOCK_ROS + code], capture_output=True,
                          text=True, timeout=300, env=dict(os.environ, VPEC_DEBUG=""))


def test_the_core_and_every_other_module_import_without_rclpy() -> None:
    proc = _python(
        "import importlib, pkgutil, vpec_skills\n"
        "from vpec_skills.cli.main import build_parser\n"
        "build_parser()\n"
        "skip = ('vpec_skills.ros2.node', 'vpec_skills.ros2.client', 'vpec_skills.skills.trees')\n"
        "for m in pkgutil.walk_packages(vpec_skills.__path__, 'vpec_skills.'):\n"
        "    if m.name not in skip:\n"
        "        importlib.import_module(m.name)\n"
        "print('imported')\n"
    )
    assert proc.returncode == 0, proc.stderr
    assert "imported" in proc.stdout


def test_without_rclpy_the_node_and_the_command_name_the_extra() -> None:
    proc = _python(
        "from vpec_skills.errors import BackendUnavailableError\n"
        "try:\n"
        "    import vpec_skills.ros2.node\n"
        "except BackendUnavailableError as exc:\n"
        "    print('error:', exc)\n"
        "from vpec_skills.cli.main import main\n"
        "raise SystemExit(main(['ros2', 'node', '--driver', 'fake', '--camera', 'fake', "
        "'--estimator', 'fake']))\n"
    )
    assert proc.returncode == 1, proc.stderr
    assert "error: the ROS 2 face needs rclpy" in proc.stdout
    assert "vpec ros2: error:" in proc.stderr and "vpec-skills[ros2]" in proc.stderr
    assert "internal error" not in proc.stderr


@pytest.fixture
def ros(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Iterator[Any]:
    """An rclpy context on this run's domain, localhost only."""
    monkeypatch.setenv("ROS_DOMAIN_ID", str(DOMAIN_ID))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "ros-log"))
    import rclpy

    from vpec_skills.ros2.node import init_ros, shutdown_ros

    context = rclpy.Context()
    init_ros(context, DOMAIN_ID)
    yield context
    shutdown_ros(context)


RATE = 20.0
"""Control steps per second of the test node: a 3 N press on the fake rig takes about 110
frames (over 5 s), so a skill is still running when the next service calls arrive."""


@pytest.fixture
def fake_node(ros: Any) -> Iterator[Any]:
    """A SkillNode named /vpec on the fake rig, its control loop spinning in a thread."""
    from vpec_fake.rig import make_context

    from vpec_skills.cli.ros2_cmd import builtin_services
    from vpec_skills.ros2.node import SkillNode

    _, _, ctx = make_context()
    node = SkillNode(ctx, builtin_services(), context=ros, rate=RATE)
    stop = threading.Event()
    loop = threading.Thread(target=node.spin, args=(stop,), daemon=True)
    loop.start()
    yield node
    stop.set()
    loop.join(timeout=30)
    assert not loop.is_alive()


@pytest.fixture
def client(ros: Any, fake_node: Any) -> Iterator[Any]:
    """A second ROS node, the planner's side, that also receives the pressure images."""
    from vpec_skills.ros2.client import SkillClient

    c = SkillClient("/vpec", context=ros, images=True)
    yield c
    c.close()


@needs_rclpy
def test_make_contact_over_ros_succeeds_with_the_true_force_in_tolerance(
    ros: Any, fake_node: Any, client: Any
) -> None:
    from vpec_skills.ros2.client import SkillClient, run_of

    idle = client.wait_for(lambda d: d["run"] == 0, timeout=30)
    assert idle["status"] == "IDLE" and idle["skill"] is None
    planner = SkillClient("/vpec", name="planner", context=ros)
    ok, message = planner.call("make_contact")
    assert ok, message
    run = run_of(message)
    assert run == 1
    planner.close()  # the planner goes away mid-run: the skill carries on under its own limits
    doc = client.wait_done(run)
    assert doc["skill"] == "make_contact" and doc["status"] == "SUCCEEDED", doc
    m = doc["metrics"]
    assert m["target_force"] == 3.0 and m["tolerance"] == 0.3
    assert abs(m["gt_force"] - m["target_force"]) <= m["tolerance"]
    phases = [d["phase"] for d in client.statuses if d["run"] == run]
    assert phases[0] == "approach" and phases[-1] == "succeeded"
    assert all(d["status"] == "RUNNING" for d in client.statuses if d["run"] == run
               and d["phase"] not in ("succeeded",))
    pressure = client.wait_pressure(client.pressure_count + 2)
    frame = fake_node.ctx.last.frame.image
    assert pressure.shape == frame.shape[:2]
    assert pressure.max() > 0  # still pressing after success: the fingertips show
    assert client.contact is True and client.force is not None
    assert abs(client.force - m["force"]) < m["tolerance"]


@needs_rclpy
def test_one_skill_at_a_time_and_cancel_stops_the_robot(fake_node: Any, client: Any) -> None:
    from rclpy.parameter import Parameter

    from vpec_skills.ros2.client import run_of

    ok, message = client.call("make_contact")
    assert ok, message
    run = run_of(message)
    client.wait_for(lambda d: d["run"] == run and d["phase"] == "approach", timeout=30)
    fake_node.node.set_parameters([Parameter("make_contact.max_force", value=20.0)])
    for service in ("make_contact", "grasp"):
        ok, refused = client.call(service)
        assert not ok and f"make_contact is running (run {run}" in refused, refused
    skill = fake_node.skill
    assert skill.safety.max_force == 8.0  # a parameter set mid-run waits for the next start
    world = fake_node.ctx.driver.world
    stops = world.stops
    ok, message = client.call("cancel")
    assert ok and message.startswith("make_contact cancelled"), message
    doc = client.wait_done(run)
    assert doc["status"] == "CANCELLED" and doc["reason"] == "CANCELLED", doc
    assert world.stops > stops
    assert fake_node.ctx.driver.commands[-1][0] == "stop"
    lift = world.lift
    client.wait_pressure(client.pressure_count + 3)  # the loop keeps stepping, idle
    assert world.lift == lift and not fake_node.ctx.driver.state().moving
    ok, message = client.call("cancel")
    assert ok and message == "no skill was running"
    ok, message = client.call("make_contact")
    assert ok and run is not None and run_of(message) == run + 1
    assert fake_node.skill.safety.max_force == 20.0


@needs_rclpy
def test_bad_parameters_are_refused_with_the_reason(fake_node: Any, client: Any) -> None:
    from rclpy.parameter import Parameter

    fake_node.node.set_parameters([Parameter("make_contact.target_force", value=9.0)])
    ok, message = client.call("make_contact")
    assert not ok and message.startswith("make_contact: ") and "max_force" in message, message
    assert fake_node.skill is None


@needs_rclpy
def test_the_node_checks_its_names_and_start_values(ros: Any) -> None:
    from vpec_fake.rig import make_context

    from vpec_skills.cli.ros2_cmd import builtin_services
    from vpec_skills.ros2.node import SkillNode, SkillService

    _, _, ctx = make_context()
    with pytest.raises(InvalidInputError, match=r"unknown parameter\(s\) \['make_contact.force'\]"):
        SkillNode(ctx, builtin_services(), context=ros, overrides={"make_contact.force": 2.0})
    with pytest.raises(InvalidInputError, match=r"make_contact\.tolerance must be a float"):
        SkillNode(ctx, builtin_services(), context=ros,
                  overrides={"make_contact.tolerance": "small"})
    bad = SkillService("Cancel", {}, lambda values, c: None)  # type: ignore[arg-type,return-value]
    with pytest.raises(InvalidInputError, match="'Cancel'"):
        SkillNode(ctx, [bad], context=ros)
    node = SkillNode(ctx, builtin_services(), context=ros,
                     overrides={"make_contact.target_force": 2, "grasp.object": "washer"})
    try:
        assert node.parameters("make_contact")["target_force"] == 2.0
        assert node.parameters("grasp")["object"] == "washer"
        assert node.parameters("trace_path") == {
            "force": 2.0, "side": 0.08, "speed": 0.01, "open_loop": False, "max_force": 8.0,
            "controller": "bangbang",
        }
    finally:
        node.close()


@needs_rclpy
def test_sigint_to_vpec_ros2_node_cancels_the_skill_and_stops(ros: Any) -> None:
    from vpec_skills.ros2.client import SkillClient, run_of

    proc = spawn_vpec("ros2", "node", "--driver", "fake", "--camera", "fake", "--estimator",
                      "fake", "--detector", "fake", "--rate", "20")
    try:
        assert proc.stderr is not None
        ready = b""
        while b"vpec ros2 node: /vpec" not in ready:
            line = proc.stderr.readline()
            assert line, f"the node ended: {ready!r}"
            ready += line
        assert b"/vpec/make_contact, /vpec/trace_path, /vpec/grasp, /vpec/cancel" in ready
        client = SkillClient("/vpec", context=ros)
        ok, message = client.call("make_contact")
        assert ok, message
        run = run_of(message)
        client.wait_for(lambda d: d["run"] == run and d["phase"] == "approach", timeout=60)
        proc.send_signal(signal.SIGINT)
        doc = client.wait_done(run, timeout=60)
        client.close()
        assert doc["status"] == "CANCELLED" and doc["reason"] == "INTERRUPTED", doc
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 130, err
        assert b"vpec ros2 node: SIGINT: the robot is stopped" in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@needs_rclpy
def test_the_grasp_service_takes_the_detector_for_its_object_parameter() -> None:
    from vpec_fake.rig import make_context

    from vpec_skills.cli.ros2_cmd import builtin_services

    _, _, ctx = make_context(detector=False)
    det = object()
    asked: list[str] = []

    def detectors(obj: str) -> object:
        asked.append(obj)
        return det

    grasp = next(s for s in builtin_services(detectors) if s.name == "grasp")
    skill = grasp.build({**grasp.parameters, "object": "washer"}, ctx)
    assert skill.name == "grasp" and asked == ["washer"] and ctx.detector is det
    ctx.detector = None
    plain = next(s for s in builtin_services() if s.name == "grasp")
    with pytest.raises(InvalidInputError, match="grasp needs an object detector"):
        plain.build(dict(plain.parameters), ctx)


@dataclass(frozen=True)
class TouchParams:
    """The parameters of :class:`Touch`."""

    value: float = 1.0


class Touch(Skill[TouchParams]):
    """A skill that succeeds on its first frame, with a metric that is not a number."""

    name = "touch"
    Params = TouchParams

    def _begin(self) -> None:
        self.phase = "touch"

    def _step(self, obs: Observation) -> Outcome | None:
        self.metrics = {"ratio": math.nan, "value": self.params.value}
        return succeed("touched")


@needs_rclpy
def test_a_skill_of_ones_own_is_a_service_too_and_nan_is_null(ros: Any) -> None:
    from vpec_fake.rig import make_context

    from vpec_skills.ros2.client import SkillClient, run_of
    from vpec_skills.ros2.node import SkillNode, SkillService

    _, _, ctx = make_context()
    touch = SkillService("touch", {"value": 2.0}, lambda v, c: Touch(value=v["value"]))
    node = SkillNode(ctx, [touch], name="own", context=ros, rate=RATE)
    stop = threading.Event()
    loop = threading.Thread(target=node.spin, args=(stop,), daemon=True)
    loop.start()
    client = SkillClient("/own", context=ros)
    try:
        ok, message = client.call("touch")
        assert ok and message == "touch started (run 1)", message
        doc = client.wait_done(run_of(message))
        assert doc["status"] == "SUCCEEDED" and doc["metrics"] == {"ratio": None, "value": 2.0}
    finally:
        client.close()
        stop.set()
        loop.join(timeout=30)


@needs_rclpy
def test_ros_shutdown_mid_run_cancels_the_skill_and_stops_the_robot(ros: Any) -> None:
    from vpec_fake.rig import make_context

    from vpec_skills.cli.ros2_cmd import builtin_services
    from vpec_skills.ros2.client import SkillClient
    from vpec_skills.ros2.node import SkillNode, shutdown_ros

    world, driver, ctx = make_context()
    node = SkillNode(ctx, builtin_services(), context=ros, rate=RATE)
    errors: list[BaseException] = []

    def spin() -> None:
        try:
            node.spin()
        except BaseException as exc:
            errors.append(exc)

    loop = threading.Thread(target=spin, daemon=True)
    loop.start()
    client = SkillClient("/vpec", context=ros)
    ok, message = client.call("make_contact")
    assert ok, message
    client.wait_for(lambda d: d["phase"] == "approach", timeout=30)
    client.close()
    stops = world.stops
    shutdown_ros(ros)
    loop.join(timeout=30)
    assert not loop.is_alive()
    assert errors == [], "a shutdown that cuts a step short is the loop's end, not an error"
    assert node.skill is not None and node.skill.result is not None
    assert node.skill.result.status is Status.CANCELLED
    assert world.stops > stops and driver.commands[-1][0] == "stop"
