"""``vpec record``: capture synchronised camera frames and pressure-sensor frames into the VPEC
sequence format (``vpec train`` reads it).

Every frame is on disk and in the sequence's journal as soon as it is read, so a recording
killed outright (SIGKILL, a crash, a power cut) reads back up to its last complete frame, and
``vpec data repair`` closes it. Ctrl-C or SIGTERM stops the rig's robot, closes the sequence
with the frames so far and exits 130 or 143; the sequence is closed too when a camera or the
sensor fails part-way.

Each time step reads every camera once (each blocks until its next frame) and then the sensor's
latest frame; the step's timestamp is the first camera's. The skew between the sensor's and the
camera's timestamps is kept per frame and summarised. Cameras and sensors are plugins, named on
the command line or in a rig YAML::

    cameras:
      - name: opencv
        options: {source: 0, width: 1280, height: 720}
        calibration: cam0.json          # from `vpec calibrate`
    sensor: {name: sensel, options: {}}
    gripper: tendon
    driver: {name: sim, options: {scene: tendon_sensor}}   # optional, for plugins taking driver=
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from vpec_skills.cli import signals
from vpec_skills.cli.base import Command, add_json_flag, emit_json, parse_options
from vpec_skills.errors import CalibrationError, InvalidInputError
from vpec_skills.types import GRIPPERS, Frame
from vpec_skills.utils import progress


@dataclass
class PluginSpec:
    """A plugin to load: its name, options and (cameras) calibration file."""

    name: str
    options: dict[str, Any] = field(default_factory=dict)
    calibration: str | None = None


@dataclass
class Rig:
    """What to record from."""

    cameras: list[PluginSpec]
    sensor: PluginSpec
    gripper: str = "tendon"
    driver: PluginSpec | None = None


def _spec(d: Any, what: str) -> PluginSpec:
    if isinstance(d, str):
        return PluginSpec(d)
    if not isinstance(d, dict) or "name" not in d:
        raise InvalidInputError(f"rig {what} must be a name or a mapping with 'name', got {d!r}")
    return PluginSpec(str(d["name"]), dict(d.get("options") or {}), d.get("calibration"))


def load_rig(path: str | Path) -> Rig:
    """Parse a rig YAML (see the module docstring)."""
    try:
        doc = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise InvalidInputError(f"cannot read rig {path}: {exc}") from exc
    if not isinstance(doc, dict) or not doc.get("cameras") or not doc.get("sensor"):
        raise InvalidInputError(f"rig {path} needs 'cameras' (a list) and 'sensor'")
    cams = doc["cameras"] if isinstance(doc["cameras"], list) else [doc["cameras"]]
    return Rig(
        cameras=[_spec(c, "camera") for c in cams],
        sensor=_spec(doc["sensor"], "sensor"),
        gripper=str(doc.get("gripper", "tendon")),
        driver=_spec(doc["driver"], "driver") if doc.get("driver") else None,
    )


def _rig_from_args(args: argparse.Namespace) -> Rig:
    if args.rig:
        rig = load_rig(args.rig)
        if args.gripper:
            rig.gripper = args.gripper
        return rig
    if not args.camera or not args.sensor:
        raise InvalidInputError("name at least one --camera and a --sensor, or give --rig FILE")
    cams = []
    opts = args.camera_option or []
    cals = args.calibration or []
    for i, name in enumerate(args.camera):
        o = opts[i] if i < len(opts) else []
        cams.append(PluginSpec(name, parse_options(o), cals[i] if i < len(cals) else None))
    driver = PluginSpec(args.driver, parse_options(args.driver_option)) if args.driver else None
    return Rig(cams, PluginSpec(args.sensor, parse_options(args.sensor_option)),
               args.gripper or "tendon", driver)


def _with_driver(namespace: str, spec: PluginSpec, driver: Any) -> dict[str, Any]:
    from vpec_skills.registry import with_shared

    return with_shared(namespace, spec.name, spec.options, driver=driver)


def _stop(driver: Any) -> None:
    """Stop the rig's robot (an interrupted recording leaves nothing moving)."""
    from vpec_skills.skills.safety import call_with_timeout

    with contextlib.suppress(Exception):
        call_with_timeout("stop()", driver.stop, 1.0)


def _calibration_for(spec: PluginSpec, frame: Frame, index: int) -> Any:
    from vpec_skills.calibration import load_calibration
    from vpec_skills.data.sequence import CameraCalibration

    if spec.calibration:
        cal = load_calibration(spec.calibration)
    elif frame.homography is not None:
        K = frame.intrinsics.K if frame.intrinsics is not None else np.array(
            [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1]])
        dist = frame.intrinsics.dist if frame.intrinsics is not None else np.zeros(5)
        cal = CameraCalibration(K=K, homography=frame.homography, width=frame.size[0],
                                height=frame.size[1], dist=dist)
    else:
        raise CalibrationError(
            f"camera {index} ({spec.name}) has no calibration: run `vpec calibrate` and pass "
            "--calibration FILE (or the camera's calibration option)"
        )
    if (cal.width, cal.height) != frame.size:
        raise CalibrationError(
            f"camera {index} ({spec.name}) gives {frame.size[0]} x {frame.size[1]} frames but "
            f"its calibration is for {cal.width} x {cal.height}"
        )
    return cal


class RecordCommand(Command):
    """Record synchronised camera and pressure-sensor frames as a VPEC sequence."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("output", help="sequence folder to create")
        parser.add_argument("--rig", help="rig YAML naming cameras, sensor, gripper (and driver)")
        parser.add_argument("--camera", action="append", metavar="NAME",
                            help="camera plugin (repeatable, one per camera)")
        parser.add_argument("--camera-option", action="append", nargs="+", metavar="KEY=VALUE",
                            help="options of the matching --camera (one group per camera)")
        parser.add_argument("--calibration", action="append", metavar="FILE",
                            help="calibration JSON of the matching --camera")
        parser.add_argument("--sensor", metavar="NAME", help="pressure sensor plugin")
        parser.add_argument("--sensor-option", action="append", metavar="KEY=VALUE")
        parser.add_argument("--driver", metavar="NAME",
                            help="driver plugin passed to cameras/sensors that take driver=")
        parser.add_argument("--driver-option", action="append", metavar="KEY=VALUE")
        parser.add_argument("--gripper", choices=GRIPPERS, help="gripper used (default tendon)")
        stop = parser.add_mutually_exclusive_group(required=True)
        stop.add_argument("--frames", type=int, help="number of time steps to record")
        stop.add_argument("--duration", type=float,
                          help="seconds of camera time to record (from frame timestamps)")
        parser.add_argument("--overwrite", action="store_true",
                            help="write into an existing sequence folder")
        add_json_flag(parser)

    def run(self, args: argparse.Namespace) -> int:
        from vpec_skills.data.sequence import SequenceWriter, is_sequence
        from vpec_skills.registry import load_camera, load_driver, load_sensor

        if args.frames is not None and args.frames <= 0:
            raise InvalidInputError(f"--frames must be positive, got {args.frames}")
        if args.duration is not None and args.duration <= 0:
            raise InvalidInputError(f"--duration must be positive, got {args.duration}")
        out = Path(args.output)
        if is_sequence(out) and not args.overwrite:
            raise InvalidInputError(f"{out} already holds a sequence; pass --overwrite")
        rig = _rig_from_args(args)
        if rig.gripper not in GRIPPERS:
            raise InvalidInputError(f"unknown gripper {rig.gripper!r}; grippers: {GRIPPERS}")

        summary: dict[str, Any] = {"output": str(out), "status": "complete"}
        interrupts = signals.current()
        skews: list[float] = []
        forces: list[float] = []
        writer: SequenceWriter | None = None
        t0 = t_last = None
        bar = progress(total=args.frames, unit="frame", disable=True if args.json else None,
                       desc="recording")
        with contextlib.ExitStack() as stack:
            driver = None
            if rig.driver is not None:
                driver = stack.enter_context(load_driver(rig.driver.name, **rig.driver.options))
                interrupts.add_stop(driver.stop)
                stack.callback(interrupts.remove_stop, driver.stop)
            cams = [
                stack.enter_context(
                    load_camera(c.name, **_with_driver("vpec_skills.cameras", c, driver)))
                for c in rig.cameras
            ]
            sensor = stack.enter_context(
                load_sensor(rig.sensor.name, **_with_driver("vpec_skills.sensors", rig.sensor,
                                                            driver)))
            stack.callback(bar.close)
            try:
                while True:
                    frames = [cam.read() for cam in cams]
                    sf = sensor.read()
                    ts = frames[0].timestamp
                    if t0 is None:
                        t0 = ts
                    if args.duration is not None and ts - t0 >= args.duration:
                        break
                    if writer is None:
                        cals = [_calibration_for(c, f, i)
                                for i, (c, f) in enumerate(zip(rig.cameras, frames, strict=True))]
                        writer = SequenceWriter(
                            out, cals, rig.gripper, pitch=sf.pitch, shape=sf.pressure.shape,
                            extra={"recorded_with": "vpec record",
                                   "cameras": [c.name for c in rig.cameras],
                                   "sensor": rig.sensor.name},
                        )
                        stack.callback(writer.close)
                    skew = sf.timestamp - ts
                    writer.add([f.image for f in frames], sf.pressure / 1000.0, ts,
                               info={"camera_timestamps": [f.timestamp for f in frames],
                                     "sensor_timestamp": sf.timestamp})
                    skews.append(skew)
                    forces.append(sf.force)
                    t_last = ts
                    bar.update(1)
                    if args.frames is not None and writer.num_frames >= args.frames:
                        break
            except KeyboardInterrupt:
                summary["status"] = "interrupted"
                summary["signal"] = interrupts.name
                if driver is not None:
                    _stop(driver)
        n = 0 if writer is None else writer.num_frames
        span = 0.0 if t0 is None or t_last is None else t_last - t0
        summary.update({
            "frames": n,
            "cameras": len(rig.cameras),
            "gripper": rig.gripper,
            "duration_s": span,
            "fps": (n - 1) / span if n > 1 and span > 0 else None,
            "max_abs_skew_s": max((abs(s) for s in skews), default=None),
            "mean_force_n": float(np.mean(forces)) if forces else None,
            "max_force_n": max(forces, default=None),
        })
        return _report(summary, args.json, interrupts)


def _report(summary: dict[str, Any], as_json: bool, interrupts: signals.Interrupts) -> int:
    """Print what was recorded; the exit code (130 / 143 when interrupted)."""
    n, interrupted = summary["frames"], summary["status"] == "interrupted"
    if n == 0 and interrupted:
        print(f"interrupted ({interrupts.name}) before the first frame", file=sys.stderr)
        return interrupts.exit_code
    if n == 0:
        raise InvalidInputError("no frame was recorded (is --duration shorter than a frame?)")
    if as_json:
        emit_json(summary)
    else:
        fps = f"{summary['fps']:.1f} fps" if summary["fps"] else "one frame"
        print(f"recorded {n} frames from {summary['cameras']} camera(s) over "
              f"{summary['duration_s']:.2f} s ({fps}); max sensor skew "
              f"{summary['max_abs_skew_s']:.3f} s; peak force {summary['max_force_n']:.2f} N -> "
              f"{summary['output']}", file=sys.stderr)
    return interrupts.exit_code if interrupted else 0
