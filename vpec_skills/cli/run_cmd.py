"""``vpec run SKILL``: run one skill and keep a record of it.

``SKILL`` is any skill registered under the ``vpec_skills.skills`` entry points (``vpec plugins
--namespace vpec_skills.skills`` lists them; the built-in ones are ``make-contact``,
``trace-path`` and ``grasp``); ``--param KEY=VALUE`` sets any of its parameters (values read as
YAML: numbers, lists, mappings for a nested dataclass), on top of the options below.

Plugins are named on the command line (``--driver sim --driver-opt scene=tendon_table``) or in a
rig YAML::

    driver: {name: sim, options: {scene: grasp_penny}}
    camera: {name: sim, options: {view: 0}}
    estimator: oracle                      # or {name: vpecnet, options: {model: tendon}}
    detector: {name: color, options: {preset: penny}}

Each run writes a folder: ``result.json`` (the skill's result, metrics and, in the sim, ground
truth), ``telemetry.json`` and ``telemetry.csv`` (one row per frame), ``overlay.mp4`` (pressure
heat map on the image with fingertip peaks, target and object; the true pressure beside it in
the sim), ``force.png`` (force over time) and, for trace-path, ``path.png``.

Telemetry goes to ``telemetry.jsonl`` row by row as it is measured, so a run killed outright
keeps it (:func:`read_telemetry`). Ctrl-C or SIGTERM stops the robot, ends the skill
``CANCELLED`` (``INTERRUPTED``), writes the whole folder with what there is and exits 130 or
143; a second one exits at once after stopping the robot again.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import datetime as _dt
import inspect
import json
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from vpec_skills.cli import signals
from vpec_skills.cli.base import Command, add_json_flag, emit_json, parse_options
from vpec_skills.compliance import Compliance
from vpec_skills.data.journal import Journal, read_journal, write_json_atomic
from vpec_skills.errors import (
    CheckpointNotFoundError,
    InvalidInputError,
    PluginNotFoundError,
    VpecError,
)
from vpec_skills.fusion import SENSES
from vpec_skills.registry import SKILLS_NAMESPACE, load_skill_class, require
from vpec_skills.utils import jsonable as _jsonable
from vpec_skills.utils import progress

BUILT_IN = ("make-contact", "trace-path", "grasp")
"""The skills the options --force, --tolerance, ... --hold-time are for."""

TRACE_START = (0.0756, 0.0256)
"""Where the sim's trace-path scene puts the fingertips: an 8 cm square from here stays on the
ground-truth pressure grid (0.231 x 0.131 m)."""

GRASP_ROBOT = (0.1156, 0.0656)
GRASP_OFFSET = (0.0, 0.03)
"""The sim's grasp scene: the robot above GRASP_ROBOT, the object GRASP_OFFSET (m) away, the
centre of the grasping experiment's placement region: on the camera's side of the open
fingertips, so that no part of the gripper hides it or touches it in the view (the colour
detector drops blobs that touch the gripper, which is how it tells a held object from one on
the table)."""
GRASP_YAW = math.pi / 2
"""Long objects (cable, battery, screw) lie across the closing direction (x), as one would lay
them out to be picked."""


NO_OBJECT_HINT = (
    "the detector's options change what it looks for and where: --detector-opt KEY=VALUE, "
    "e.g. ranges='[[[5,120,90],[19,255,255]]]' (HSV), size_m=0.019x0.019, "
    "area_tolerance=4, roi_m=x0,y0,x1,y1 (surface m); docs/plugins.md lists them"
)
"""Printed with a grasp that found no object."""


@dataclass
class PluginSpec:
    """A plugin to load: its name and constructor options."""

    name: str
    options: dict[str, Any] = field(default_factory=dict)


def _spec(d: Any, what: str) -> PluginSpec | None:
    if d is None:
        return None
    if isinstance(d, str):
        return PluginSpec(d)
    if not isinstance(d, dict) or "name" not in d:
        raise InvalidInputError(f"rig {what} must be a name or a mapping with 'name', got {d!r}")
    return PluginSpec(str(d["name"]), dict(d.get("options") or {}))


def load_rig(path: str | Path) -> dict[str, PluginSpec | None]:
    """Parse a rig YAML naming driver, camera, estimator and detector (see the module doc)."""
    try:
        doc = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise InvalidInputError(f"cannot read rig {path}: {exc}") from exc
    if not isinstance(doc, dict):
        raise InvalidInputError(f"rig {path} must be a mapping with driver, camera, estimator")
    unknown = set(doc) - {"driver", "camera", "estimator", "detector"}
    if unknown:
        raise InvalidInputError(f"rig {path}: unknown key(s) {sorted(unknown)}")
    return {k: _spec(doc.get(k), k) for k in ("driver", "camera", "estimator", "detector")}


def _with(namespace: str, spec: PluginSpec, **shared: Any) -> dict[str, Any]:
    """The spec's options plus any shared object (driver=, camera=) its constructor takes."""
    from vpec_skills.registry import with_shared

    return with_shared(namespace, spec.name, spec.options, **shared)


def default_scene(skill: str, obj: str | None) -> dict[str, Any]:
    """The sim scene a skill runs in when no --scene is given."""
    if skill == "grasp":
        from vpec_skills.experiments.grasping import aperture_for

        kind = obj or "penny"
        ox, oy = GRASP_ROBOT[0] + GRASP_OFFSET[0], GRASP_ROBOT[1] + GRASP_OFFSET[1]
        return {
            "gripper": "tendon",
            "sensor": False,
            "objects": [{"kind": kind, "x": ox, "y": oy, "yaw": GRASP_YAW}],
            "robot": {"x": GRASP_ROBOT[0], "y": GRASP_ROBOT[1], "height": 0.04,
                      "gripper": aperture_for(kind)},
        }
    if skill == "trace-path":
        return {
            "gripper": "tendon",
            "sensor": False,
            "robot": {"x": TRACE_START[0], "y": TRACE_START[1], "height": 0.02, "gripper": 0.04},
        }
    return {
        "gripper": "tendon",
        "sensor": False,
        "robot": {"x": GRASP_ROBOT[0], "y": GRASP_ROBOT[1], "height": 0.04, "gripper": 0.04},
    }


def sense_line(sense: dict[str, Any]) -> str:
    """One line naming the force sense, the gripper unit and the calibration it used."""
    line = str(sense["sense"])
    comp = sense.get("compliance")
    if comp:
        line += (f" (gripper unit {sense.get('gripper_unit', '?')}, compliance of unit "
                 f"{comp['unit']}: {comp['stiffness']:.0f} N/m, {comp['source']})")
    return line


GRASP_CLOSE_FORCE = 3.0
"""The grasp's press while closing (N) in ``vpec run``: the servo is done, and a lighter
press lets the closing fingertips slide instead of loading their flexures."""
GRASP_FORCE = 5.0
"""The grasp's press (N) in ``vpec run``: at 3 N the bundled tendon model shows no fingertip
on the demo's table, so the servo would have no *where*; the fused force holds 5 N true."""


def add_rig_arguments(parser: argparse.ArgumentParser) -> None:
    """The options that load a rig (driver, camera, estimator, detector, sim scene, force
    sense), shared by ``vpec run`` and ``vpec ros2 node``."""
    parser.add_argument("--rig", help="YAML naming driver, camera, estimator, detector")
    parser.add_argument("--driver", help="driver plugin (default sim)")
    parser.add_argument("--driver-opt", action="append", metavar="KEY=VALUE")
    parser.add_argument("--camera", help="camera plugin (default: sim with the sim driver)")
    parser.add_argument("--camera-opt", action="append", metavar="KEY=VALUE")
    parser.add_argument(
        "--estimator", help="estimator plugin (default vpecnet if a bundled model exists, "
        "else oracle)"
    )
    parser.add_argument("--estimator-opt", action="append", metavar="KEY=VALUE")
    parser.add_argument("--detector", help="detector plugin for grasp (default color)")
    parser.add_argument("--detector-opt", action="append", metavar="KEY=VALUE")
    parser.add_argument("--scene", help="sim scene: preset name or YAML file")
    parser.add_argument("--seed", type=int, default=0, help="sim seed (default 0)")
    parser.add_argument("--view", type=int, default=None, help="sim camera view (default 0)")
    parser.add_argument("--sense", choices=SENSES, default="fused",
                        help="force sense: fused (default: the camera says where, the "
                        "lift's travel and effort how hard), mechanics or vision")
    parser.add_argument("--compliance", help="the gripper unit's compliance calibration "
                        "(vpec calibrate compliance; default the driver's own)")


class RunCommand(Command):
    """Run a registered skill (make-contact, trace-path, grasp, ...) and record telemetry,
    video and plots."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("skill", help="which skill to run: a name in vpec_skills.skills "
                            "(vpec plugins lists them)")
        parser.add_argument("--param", action="append", metavar="KEY=VALUE",
                            help="a parameter of the skill (repeatable; YAML values)")
        add_rig_arguments(parser)
        parser.add_argument("--object", help="grasp: object kind (sim scene and colour preset)")
        parser.add_argument("--force", type=float,
                            help=f"target force (N; default 3, trace-path 2, grasp "
                            f"{GRASP_FORCE:g}: the bundled tendon model sees a press on the "
                            "table reliably from about 5 N)")
        parser.add_argument("--tolerance", type=float, default=0.3, help="make-contact band (N)")
        parser.add_argument("--max-force", type=float, default=8.0, help="force ceiling (N)")
        parser.add_argument("--controller", choices=("bangbang", "pi"), default="bangbang")
        parser.add_argument("--timeout", type=float, help="frame-time budget (s)")
        parser.add_argument("--side", type=float, default=0.08, help="trace-path square side (m)")
        parser.add_argument("--speed", type=float, default=0.01, help="trace-path speed (m/s)")
        parser.add_argument("--waypoints", help="trace-path waypoints as JSON [[a, b], ...]")
        parser.add_argument("--units", choices=("m", "px"), default="m")
        parser.add_argument("--open-loop", action="store_true", help="trace-path without IBVS")
        parser.add_argument("--open-loop-mode", choices=("stream", "segments"), default="stream",
                            help="open loop: stream the joint path, or one move per side")
        parser.add_argument(
            "--jacobian", choices=("probe", "kinematic"), default=None,
            help="image Jacobian: probe it, or take the rigid-robot one from the homography "
            "(base = +x, arm = +y on the surface); default probe for trace-path, kinematic for "
            "grasp (a probe's base move slides the fingertips where the bundled model may lose "
            "them)",
        )
        parser.add_argument("--close-force", type=float, default=GRASP_CLOSE_FORCE,
                            help=f"grasp: the press while closing (N, default "
                            f"{GRASP_CLOSE_FORCE:g})")
        parser.add_argument("--radius", type=float, default=4.0, help="grasp radius (px)")
        parser.add_argument("--lift-height", type=float, default=0.05, help="grasp lift (m)")
        parser.add_argument("--hold-time", type=float, default=5.0, help="grasp hold (s)")
        parser.add_argument("--out", help="run folder (default runs/<skill>-<time>)")
        parser.add_argument("--no-video", action="store_true", help="skip the overlay video")
        add_json_flag(parser)

    def run(self, args: argparse.Namespace) -> int:
        specs = self._specs(args)
        out = Path(args.out) if args.out else Path("runs") / (
            f"{args.skill}-{_dt.datetime.now().strftime('%Y%m%d-%H%M%S')}"
        )
        out.mkdir(parents=True, exist_ok=True)
        notes: list[str] = []
        interrupts = signals.current()
        with contextlib.ExitStack() as stack:
            ctx, truth = self._context(args, specs, stack, notes)
            interrupts.add_stop(ctx.driver.stop)
            stack.callback(interrupts.remove_stop, ctx.driver.stop)
            skill = self._skill(args, ctx)
            recorder = Recorder(out, fps=_rate(ctx), video=not args.no_video)
            stack.enter_context(recorder)
            ctx.observers.append(recorder.observe)
            result, interrupted = self._run_with_progress(skill, ctx, quiet=args.json)
            if interrupted:
                notes.append(f"interrupted ({interrupts.name}): the robot was stopped; "
                             "telemetry, plots and the video so far are kept")
            if str(result.reason) == "NO_OBJECT":
                notes.append(NO_OBJECT_HINT)
            latency = ctx.latency
            doc = result.to_dict()
            doc["filter"] = dataclasses.asdict(ctx.filter.stats)
            doc["command_latency_s"] = latency
            doc["control_period_s"] = ctx.period
            doc["run_dir"] = str(out)
            doc["plugins"] = {k: (v.name if v else None) for k, v in specs.items()}
            doc["estimator_backend"] = getattr(ctx.estimator, "backend", None)
            doc["force_sense"] = ctx.describe_sense()
            if notes:
                doc["notes"] = notes
            if truth:
                doc["ground_truth"] = _truth_summary(result)
            write_json_atomic(out / "result.json", doc, default=_jsonable)
            recorder.finish(result, skill)
        if args.json:
            emit_json(doc)
        else:
            for n in notes:
                print(f"note: {n}", file=sys.stderr)
            print(f"{result.skill}: {result.status} ({result.reason}) - {result.message}")
            for k, v in result.metrics.items():
                if isinstance(v, float):
                    print(f"  {k}: {v:.4g}")
                elif v is not None:
                    print(f"  {k}: {v}")
            print(f"  command latency: {1000 * latency:.0f} ms (frame to command)")
            if doc["estimator_backend"]:
                print(f"  estimator: {doc['plugins']['estimator']} on {doc['estimator_backend']}")
            print(f"  force sense: {sense_line(doc['force_sense'])}")
            print(f"run folder: {out}")
        if interrupted:
            return interrupts.exit_code
        return 0 if result.succeeded else 1

    def _specs(self, args: argparse.Namespace) -> dict[str, PluginSpec | None]:
        require(SKILLS_NAMESPACE, args.skill)
        specs: dict[str, PluginSpec | None] = (
            load_rig(args.rig) if args.rig
            else {"driver": None, "camera": None, "estimator": None, "detector": None}
        )
        if args.skill == "grasp" and specs["detector"] is None and not args.detector:
            specs["detector"] = PluginSpec("color", {"preset": args.object or "penny"})
        for key in ("driver", "camera", "estimator", "detector"):
            name = getattr(args, key)
            opts = parse_options(getattr(args, f"{key}_opt"))
            if name:
                specs[key] = PluginSpec(name, opts)
            elif opts:
                if specs[key] is None:
                    raise InvalidInputError(f"--{key}-opt given without --{key}")
                specs[key].options.update(opts)  # type: ignore[union-attr]
        if specs["driver"] is None:
            specs["driver"] = PluginSpec("sim")
        for key, spec in specs.items():
            if spec is not None:
                require(f"vpec_skills.{key}s", spec.name)
        drv = specs["driver"]
        assert drv is not None
        if drv.name == "sim":
            if args.scene:
                drv.options["scene"] = args.scene
            drv.options.setdefault("scene", default_scene(args.skill, args.object))
            drv.options.setdefault("seed", args.seed)
        if specs["camera"] is None:
            if drv.name != "sim":
                raise InvalidInputError("name a --camera for a real driver (e.g. --camera opencv)")
            specs["camera"] = PluginSpec("sim")
        cam = specs["camera"]
        if cam is not None and cam.name == "sim":
            cam.options.setdefault("view", args.view if args.view is not None else 0)
        return specs

    def _context(
        self,
        args: argparse.Namespace,
        specs: dict[str, PluginSpec | None],
        stack: contextlib.ExitStack,
        notes: list[str],
    ) -> tuple[Any, bool]:
        from vpec_skills.interfaces import GroundTruthSource
        from vpec_skills.registry import load_camera, load_detector, load_driver, load_estimator
        from vpec_skills.skills import SkillContext

        ds, cs = specs["driver"], specs["camera"]
        assert ds is not None and cs is not None
        driver = stack.enter_context(load_driver(ds.name, **ds.options))
        camera = stack.enter_context(
            load_camera(cs.name, **_with("vpec_skills.cameras", cs, driver=driver))
        )
        es = specs["estimator"]
        if es is None:
            estimator = self._default_estimator(driver, camera, notes)
            specs["estimator"] = PluginSpec(getattr(estimator, "plugin_name", "oracle"))
        else:
            estimator = load_estimator(
                es.name, **_with("vpec_skills.estimators", es, driver=driver, camera=camera)
            )
        stack.enter_context(estimator)
        detector = None
        if specs["detector"] is not None:
            dspec = specs["detector"]
            detector = stack.enter_context(
                load_detector(dspec.name, **_with("vpec_skills.detectors", dspec, driver=driver))
            )
        truth = isinstance(driver, GroundTruthSource)
        comp = Compliance.load(args.compliance) if args.compliance else None
        rate = _control_rate(driver)
        return SkillContext(driver, camera, estimator, detector, sense=args.sense,
                            compliance=comp, period=None if rate is None else 1.0 / rate), truth

    @staticmethod
    def _default_estimator(driver: Any, camera: Any, notes: list[str]) -> Any:
        from vpec_skills.registry import load_estimator

        gripper = getattr(driver, "gripper", "tendon")
        try:
            est = load_estimator("vpecnet", model=gripper)
            est.plugin_name = "vpecnet"  # type: ignore[attr-defined]
            return est
        except (PluginNotFoundError, CheckpointNotFoundError) as exc:
            reason = str(exc).splitlines()[0]
        except (VpecError, ImportError, OSError) as exc:
            raise InvalidInputError(
                f"the vpecnet estimator is installed but failed to load ({exc}); fix it, or "
                "run on exact pressure with --estimator oracle"
            ) from exc
        try:
            est = load_estimator("oracle", driver=driver, camera=camera)
        except VpecError as exc:
            raise InvalidInputError(
                f"no bundled vpecnet model ({reason}) and the oracle needs the sim driver: "
                "name an --estimator"
            ) from exc
        notes.append(f"no bundled vpecnet model ({reason}); using the oracle estimator")
        est.plugin_name = "oracle"  # type: ignore[attr-defined]
        return est

    def _skill(self, args: argparse.Namespace, ctx: Any) -> Any:
        """The skill named on the command line, with the options and ``--param`` values."""
        cls = load_skill_class(args.skill)
        kw = self._built_in(args) if args.skill in BUILT_IN else {}
        kw.update(parse_options(args.param))
        if "detector" in inspect.signature(cls).parameters:
            kw["detector"] = ctx.detector
        if args.skill == "grasp" and "empty_close" not in kw:
            from vpec_skills.skills.grasp import GraspParams
            from vpec_skills.skills.held import measure_empty_close

            kw["empty_close"] = measure_empty_close(
                ctx.driver, GraspParams().close_aperture or 0.0, ctx.camera)
        return cls(**kw)

    @staticmethod
    def _built_in(args: argparse.Namespace) -> dict[str, Any]:
        """A built-in skill's parameters from the command line's options."""
        from vpec_skills.control import ForceParams
        from vpec_skills.skills import square
        from vpec_skills.skills.grasp import GraspParams

        fp = ForceParams(controller=args.controller)
        if args.skill == "grasp":
            fp = dataclasses.replace(GraspParams().force_params, controller=args.controller)
        extra: dict[str, Any] = {}
        if args.timeout:
            extra["timeout"] = args.timeout
        if args.skill == "make-contact":
            return dict(target_force=args.force or 3.0, tolerance=args.tolerance,
                        max_force=args.max_force, force_params=fp, **extra)
        if args.skill == "trace-path":
            if args.waypoints:
                try:
                    wps = json.loads(args.waypoints)
                except json.JSONDecodeError as exc:
                    raise InvalidInputError(f"--waypoints must be JSON: {exc}") from None
            else:
                wps = square(args.side)
            if args.jacobian == "kinematic":
                extra["jacobian"] = "kinematic"
            return dict(waypoints=wps, units=args.units, force=args.force or 2.0,
                        max_force=args.max_force, speed=args.speed, open_loop=args.open_loop,
                        open_loop_mode=args.open_loop_mode, point="fingertips",
                        force_params=fp, **extra)
        if args.jacobian in (None, "kinematic"):
            extra["jacobian"] = "kinematic"
        return dict(force=args.force or GRASP_FORCE, close_force=args.close_force,
                    radius=args.radius, lift_height=args.lift_height, hold_time=args.hold_time,
                    max_force=args.max_force, force_params=fp, **extra)

    @staticmethod
    def _run_with_progress(skill: Any, ctx: Any, quiet: bool) -> tuple[Any, bool]:
        """Tick the skill to its end; on Ctrl-C or SIGTERM stop it, ``CANCELLED`` (``INTERRUPTED``).

        Returns:
            The result, and whether it was interrupted.
        """
        from vpec_skills.skills import Reason, Status

        bar = progress(total=None, unit="frame", desc=skill.name, disable=True if quiet else None)
        interrupted = False
        try:
            skill.start(ctx)
            while skill.tick() is Status.RUNNING:
                s = ctx.last.state if ctx.last is not None else None
                if s is not None:
                    bar.set_postfix_str(f"{skill.phase} F={s.force:.2f} N", refresh=False)
                bar.update(1)
        except KeyboardInterrupt:
            interrupted = True
            skill.cancel(Reason.INTERRUPTED)
        finally:
            if skill.status is Status.RUNNING:
                skill.cancel()
            bar.close()
        if skill.result is None:
            return _interrupted_while_finishing(skill, ctx), True
        return skill.result, interrupted


def _interrupted_while_finishing(skill: Any, ctx: Any) -> Any:
    """The result of a skill whose own ending a Ctrl-C cut short: stop again, keep the trace."""
    from vpec_skills.skills import Reason, SkillResult, Status
    from vpec_skills.skills.safety import call_with_timeout

    with contextlib.suppress(Exception):
        call_with_timeout("stop()", ctx.driver.stop, 1.0)
    return SkillResult(skill.name, Status.CANCELLED, Reason.INTERRUPTED,
                       "interrupted while the skill was ending", trace=list(ctx.trace))


def _control_rate(driver: Any) -> float | None:
    """The control rate (Hz) a simulated driver's world runs at, else None."""
    r = getattr(getattr(driver, "world", None), "control_rate", None)
    return float(r) if r else None


def _rate(ctx: Any) -> float:
    return _control_rate(ctx.driver) or 12.0


def _truth_summary(result: Any) -> dict[str, Any]:
    rows = [r for r in result.trace if r.get("gt_force") is not None]
    if not rows:
        return {}
    est = np.array([r["force"] for r in rows])
    gt = np.array([r["gt_force"] for r in rows])
    out: dict[str, Any] = {
        "final_force": float(gt[-1]),
        "final_estimate": float(est[-1]),
        "force_mae": float(np.mean(np.abs(est - gt))),
        "max_force": float(gt.max()),
    }
    for k, v in result.metrics.items():
        if k.startswith("gt_"):
            out[k[3:]] = v
    return out


TELEMETRY_JOURNAL = "telemetry.jsonl"
"""A run's telemetry as it is written: one JSON line per frame, until ``telemetry.json``."""


def read_telemetry(run_dir: str | Path) -> tuple[list[dict[str, Any]], bool]:
    """A run folder's telemetry rows, and whether the run finished writing them.

    A run that finished has ``telemetry.json``; one that was killed has only its journal,
    ``telemetry.jsonl``, read up to its last whole row (a torn last line is dropped).
    """
    d = Path(run_dir)
    if (d / "telemetry.json").is_file():
        try:
            rows = json.loads((d / "telemetry.json").read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InvalidInputError(f"cannot read {d / 'telemetry.json'}: {exc}") from None
        return list(rows), True
    if (d / TELEMETRY_JOURNAL).is_file():
        return read_journal(d / TELEMETRY_JOURNAL)[0], False
    raise InvalidInputError(f"{d} holds no telemetry (telemetry.json or {TELEMETRY_JOURNAL})")


class Recorder:
    """Writes the run folder as frames arrive: each telemetry row to ``telemetry.jsonl`` and a
    video frame now (a killed run keeps its rows up to the last), tables and plots at the end."""

    def __init__(self, out: Path, fps: float, video: bool = True) -> None:
        self.out = out
        self.fps = fps
        self.video_on = video
        self._video: Any = None
        self.snapshots: dict[str, Any] = {}
        self._vmax = 5000.0
        self._object: tuple[float, float] | None = None
        self._hooks: list[Callable[[Any, dict[str, Any]], None]] = []
        self._last: tuple[Any, dict[str, Any]] | None = None
        self._journal: Journal | None = None

    def __enter__(self) -> Recorder:
        from vpec_skills import viz

        (self.out / "telemetry.json").unlink(missing_ok=True)
        (self.out / TELEMETRY_JOURNAL).unlink(missing_ok=True)
        self._journal = Journal(self.out / TELEMETRY_JOURNAL, default=_jsonable)
        if self.video_on:
            self._video = viz.VideoWriter(self.out / "overlay.mp4", fps=self.fps)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._journal is not None:
            self._journal.close()
        if self._video is not None:
            self._video.close()

    def render(self, obs: Any, row: dict[str, Any]) -> Any:
        """The annotated frame (estimate left; ground truth right when the sim knows it)."""
        from vpec_skills import viz
        from vpec_skills.pressure import warp_to_image

        img = obs.frame.image
        est = obs.pressure.pressure if obs.pressure is not None else np.zeros(img.shape[:2])
        self._vmax = max(self._vmax, float(np.nanmax(est)) if est.size else 0.0)
        left = viz.overlay(img, est, alpha=0.85, vmax_pa=self._vmax)
        s = obs.state
        for tr, c in ((s.left, viz.CYAN), (s.right, viz.MAGENTA)):
            if tr is not None:
                left = viz.draw_markers(left, [tr.position], c, radius=5)
        if s.peak_max is not None:
            left = viz.draw_markers(left, [s.peak_max], viz.YELLOW, marker="cross", radius=4)
        if row.get("target_u") is not None:
            left = viz.draw_markers(
                left, [(row["target_u"], row["target_v"])], viz.GREEN, "target", marker="cross"
            )
        left = viz.put_text(left, f"t={obs.t:5.2f}s  F={s.force:5.2f} N  {row.get('phase', '')}",
                            (6, 18))
        panels = [left]
        tr = obs.truth
        if tr is not None and tr.pressure is not None and obs.frame.homography is not None:
            w, h = obs.frame.size
            gtp = warp_to_image(tr.pressure.pressure, tr.pressure.pitch, obs.frame.homography, w, h)
            right = viz.overlay(img, gtp, alpha=0.85, vmax_pa=self._vmax)
            right = viz.put_text(right, f"ground truth  F={tr.force:5.2f} N", (6, 18))
            panels.append(right)
        return viz.hstack(panels) if len(panels) > 1 else panels[0]

    def observe(self, obs: Any, row: dict[str, Any]) -> None:
        """Observer hook of the SkillContext: the row to the journal, a video frame, stills."""
        self._last = (obs, row)
        if self._journal is not None:
            self._journal.append(row)
        need_still = (
            "first" not in self.snapshots
            or (row.get("contact") and "contact" not in self.snapshots)
            or row.get("phase") in ("servo", "close", "hold", "trace")
        )
        if not (self._video is not None or need_still):
            return
        frame = self.render(obs, row)
        if self._video is not None:
            self._video.write(frame)
        if "first" not in self.snapshots:
            self.snapshots["first"] = frame
        if row.get("contact") and "contact" not in self.snapshots:
            self.snapshots["contact"] = frame
        phase = row.get("phase")
        if phase in ("servo", "close", "hold", "trace"):
            self.snapshots.setdefault(str(phase), frame)
        self.snapshots["last"] = frame

    def finish(self, result: Any, skill: Any) -> None:
        """Write telemetry (JSON, CSV), the force plot, the path plot and the stills."""
        from vpec_skills import viz

        rows = result.trace
        write_json_atomic(self.out / "telemetry.json", rows, default=_jsonable, indent=None)
        if self._journal is not None:
            self._journal.close()
            self._journal = None
        (self.out / TELEMETRY_JOURNAL).unlink(missing_ok=True)
        keys: list[str] = []
        for r in rows:
            keys.extend(k for k in r if k not in keys)
        with (self.out / "telemetry.csv").open("w", newline="") as fh:
            wr = csv.DictWriter(fh, fieldnames=keys)
            wr.writeheader()
            for r in rows:
                wr.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in keys})
        if rows:
            t = [r["t"] for r in rows]
            series = {
                "estimate (filtered)": [r["force"] for r in rows],
                "estimate (raw)": [math.nan if r["raw_force"] is None else r["raw_force"]
                                   for r in rows],
            }
            if all(r.get("gt_force") is not None for r in rows):
                series["ground truth"] = [r["gt_force"] for r in rows]
            target = next((r["target_force"] for r in rows if r.get("target_force")), None)
            viz.force_plot(self.out / "force.png", t, series, target=target,
                           title=f"{result.skill}: {result.status} ({result.reason})")
        path = getattr(skill, "path_px", None)
        if path is not None:
            paths = {"reference": path, "estimated contact": skill.measured_px}
            viz.path_plot(self.out / "path.png", paths, title=result.skill)
        if self._last is not None:
            self.snapshots["last"] = self.render(*self._last)
        for name, img in self.snapshots.items():
            viz.save_png(self.out / f"still_{name}.png", img)
