"""``vpec ros2 node | call``: the skills as ROS 2 services, the pressure as ROS 2 topics.

``vpec ros2 node`` loads a rig as ``vpec run`` does (``--rig`` or ``--driver`` ...) and runs
:class:`~vpec_skills.ros2.node.SkillNode` on it with today's three skills, ``~/make_contact``,
``~/trace_path`` and ``~/grasp``, whose ROS parameters are ``vpec run``'s options of the same
names (``make_contact.target_force`` is ``--force``); ``vpec ros2 call SERVICE`` calls one and,
with ``--wait``, prints the status document it ends with. Ctrl-C or SIGTERM stops the robot and
exits 130 or 143. Both need the ``ros2`` extra (or a sourced ROS 2); docs/ros2.md shows them.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from collections.abc import Callable, Mapping
from typing import Any

from vpec_skills.cli import signals
from vpec_skills.cli.base import Command, parse_options
from vpec_skills.cli.run_cmd import (
    BUILT_IN,
    GRASP_FORCE,
    PluginSpec,
    RunCommand,
    _with,
    add_rig_arguments,
    load_rig,
)
from vpec_skills.errors import InvalidInputError

PARAMETERS: dict[str, dict[str, str]] = {
    "make_contact": {"target_force": "force", "tolerance": "tolerance",
                     "max_force": "max_force", "controller": "controller"},
    "trace_path": {"force": "force", "side": "side", "speed": "speed", "open_loop": "open_loop",
                   "max_force": "max_force", "controller": "controller"},
    "grasp": {"object": "object", "force": "force", "close_force": "close_force",
              "radius": "radius", "lift_height": "lift_height", "hold_time": "hold_time",
              "max_force": "max_force", "controller": "controller"},
}
"""Each built-in skill's ROS parameters, and the ``vpec run`` option each one sets."""

UNSET_DEFAULTS: dict[tuple[str, str], Any] = {
    ("make_contact", "force"): 3.0, ("trace_path", "force"): 2.0, ("grasp", "force"): GRASP_FORCE,
    ("grasp", "object"): "penny",
}
"""``vpec run``'s defaults for the options it leaves unset (None) until a skill is chosen."""


def run_defaults(cli_skill: str) -> argparse.Namespace:
    """``vpec run <cli_skill>``'s options with nothing given."""
    parser = argparse.ArgumentParser()
    RunCommand().add_arguments(parser)
    return parser.parse_args([cli_skill])


def builtin_services(detectors: Callable[[str], Any] | None = None) -> list[Any]:
    """Today's three skills as :class:`~vpec_skills.ros2.node.SkillService` entries, built as
    ``vpec run`` builds them.

    Args:
        detectors: the object detector for a grasp's ``object`` parameter (called at each
            grasp); None keeps the context's own detector.
    """
    from vpec_skills.ros2.node import SkillService

    out = []
    for name, flags in PARAMETERS.items():
        cli_skill = name.replace("_", "-")
        base = run_defaults(cli_skill)
        params = {p: (UNSET_DEFAULTS[(name, f)] if getattr(base, f) is None else getattr(base, f))
                  for p, f in flags.items()}
        out.append(SkillService(name, params, _builder(cli_skill, flags, detectors)))
    return out


def _builder(cli_skill: str, flags: Mapping[str, str],
             detectors: Callable[[str], Any] | None) -> Callable[[dict[str, Any], Any], Any]:
    def build(values: dict[str, Any], ctx: Any) -> Any:
        ns = run_defaults(cli_skill)
        for key, value in values.items():
            setattr(ns, flags[key], value)
        if cli_skill == "grasp" and detectors is not None:
            ctx.detector = detectors(str(values["object"]))
        if cli_skill == "grasp" and ctx.detector is None:
            raise InvalidInputError("grasp needs an object detector: name one in the rig")
        return RunCommand()._skill(ns, ctx)

    return build


class Ros2Command(Command):
    """The skills as ROS 2 services and the pressure as topics (node), or call one (call)."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        sub = parser.add_subparsers(dest="ros2_command", metavar="{node,call}", required=True)
        node = sub.add_parser("node", help="run the ROS 2 node on a rig (as vpec run loads it)")
        add_rig_arguments(node)
        node.add_argument("--scene-for", choices=BUILT_IN, default="make-contact",
                          help="sim: the default scene of this skill (vpec run's), when no "
                          "--scene is given")
        node.add_argument("--object", help="sim: the grasp scene's object (with --scene-for "
                          "grasp); also the grasp.object parameter's start value")
        node.add_argument("--name", default="vpec", help="node name (default vpec)")
        node.add_argument("--namespace", default="", help="node namespace")
        node.add_argument("--param", action="append", metavar="SKILL.NAME=VALUE",
                          help="a ROS parameter's start value, e.g. make_contact.target_force=2")
        node.add_argument("--rate", type=float, default=0.0,
                          help="most control steps per second (default 0: the camera's pace)")
        node.add_argument("--frame-id", help="the images' frame id (default the camera's name)")
        call = sub.add_parser("call", help="call a skill node's service (std_srvs/Trigger)")
        call.add_argument("service", help="make_contact, trace_path, grasp, cancel, ...")
        call.add_argument("--node", default="/vpec", help="the skill node (default /vpec)")
        call.add_argument("--wait", action="store_true",
                          help="wait for the skill to end and print its last status (JSON)")
        call.add_argument("--timeout", type=float, default=120.0,
                          help="seconds to wait for the service and, with --wait, the end")

    def run(self, args: argparse.Namespace) -> int:
        if args.ros2_command == "call":
            return self._call(args)
        return self._node(args)

    def _node(self, args: argparse.Namespace) -> int:
        from vpec_skills.registry import load_detector
        from vpec_skills.ros2.node import SkillNode, init_ros, shutdown_ros

        ns = argparse.Namespace(**vars(args), skill=args.scene_for)
        run = RunCommand()
        specs = run._specs(ns)
        drv = specs["driver"]
        if drv is not None and drv.name == "sim":
            drv.options.setdefault("realtime", True)
        overrides = parse_options(args.param)
        if args.object:
            overrides.setdefault("grasp.object", args.object)
        interrupts = signals.current()
        notes: list[str] = []
        with contextlib.ExitStack() as stack:
            ctx, _ = run._context(ns, specs, stack, notes)
            interrupts.add_stop(ctx.driver.stop)
            stack.callback(interrupts.remove_stop, ctx.driver.stop)
            cache: dict[str, Any] = {}

            def detector(obj: str) -> Any:
                if obj not in cache:
                    spec = PluginSpec("color", {"preset": obj})
                    cache[obj] = stack.enter_context(load_detector(
                        "color", **_with("vpec_skills.detectors", spec, driver=ctx.driver)))
                return cache[obj]

            named = bool(args.detector) or bool(args.rig and load_rig(args.rig)["detector"])
            services = builtin_services(None if named else detector)
            init_ros()
            stack.callback(shutdown_ros)
            node = SkillNode(ctx, services, name=args.name, namespace=args.namespace,
                             overrides=overrides, rate=args.rate, frame_id=args.frame_id)
            for n in notes:
                print(f"note: {n}", file=sys.stderr)
            full = node.node.get_fully_qualified_name()
            print(f"vpec ros2 node: {full} on ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', 0)}"
                  f"; services {', '.join(f'{full}/{s}' for s in [*node.services, 'cancel'])}; "
                  f"plugins {', '.join(f'{k}={v.name}' for k, v in specs.items() if v)}",
                  file=sys.stderr, flush=True)
            try:
                node.spin()
            except KeyboardInterrupt:
                print(f"vpec ros2 node: {interrupts.name}: the robot is stopped", file=sys.stderr)
                return interrupts.exit_code
        return 0

    def _call(self, args: argparse.Namespace) -> int:
        from vpec_skills.ros2.client import SkillClient, run_of
        from vpec_skills.ros2.node import init_ros, shutdown_ros

        init_ros()
        client = None
        try:
            client = SkillClient(args.node, name=f"vpec_call_{os.getpid()}")
            ok, message = client.call(args.service, timeout=args.timeout)
            print(f"{args.service}: {'accepted' if ok else 'refused'}: {message}", flush=True)
            if not (ok and args.wait and run_of(message) is not None):
                return 0 if ok else 1
            doc = client.wait_done(run_of(message), timeout=args.timeout)
            print(json.dumps(doc, indent=2))
            return 0 if doc["status"] == "SUCCEEDED" else 1
        finally:
            if client is not None:
                client.close()
            shutdown_ros()
