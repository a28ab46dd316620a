"""``vpec calibrate compliance``: fit a gripper unit's fingertip spring on presses on a pressure
sensor, and its grip coupling on closes at a standing lift, for the fused force sense."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

from vpec_skills.cli.base import emit_json, parse_options
from vpec_skills.compliance import (
    fit_compliance,
    fit_grip_coupling,
    record_closes,
    record_presses,
)
from vpec_skills.errors import InvalidInputError
from vpec_skills.utils import progress


def add_compliance_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``vpec calibrate compliance`` (``--out`` is shared with ``force``)."""
    g = parser.add_argument_group("compliance calibration (vpec calibrate compliance ...)")
    g.add_argument("--driver", default="sim", help="driver plugin (default sim)")
    g.add_argument("--driver-opt", action="append", metavar="KEY=VALUE",
                   help="driver option (repeatable), e.g. gripper_unit=3 on the sim")
    g.add_argument("--sensor", default="sim", help="pressure sensor plugin: sim or sensel")
    g.add_argument("--sensor-opt", action="append", metavar="KEY=VALUE")
    g.add_argument("--unit", help="the gripper unit's name or serial, kept in the calibration")
    g.add_argument("--presses", type=int, default=6, help="presses to record (default 6)")
    g.add_argument("--max-press", type=float, default=6.0, help="press to this force (N)")
    g.add_argument("--closes", type=int, default=2,
                   help="closes of the gripper on the pressed sensor, for the grip coupling "
                        "(default 2; 0 leaves the coupling out)")


def run_compliance_calibration(args: argparse.Namespace) -> int:
    """Record presses with the driver and sensor, fit, save and report."""
    from vpec_skills.registry import load_driver, load_sensor

    if not args.out:
        raise InvalidInputError("vpec calibrate compliance needs --out PATH (a .json file)")
    if args.presses < 2:
        raise InvalidInputError(f"--presses must be at least 2, got {args.presses}")
    if args.closes < 0:
        raise InvalidInputError(f"--closes must be 0 or more, got {args.closes}")
    dopts: dict[str, Any] = parse_options(args.driver_opt)
    if args.driver == "sim":
        dopts.setdefault("latency", 0)
        dopts.setdefault("scene", f"{dopts.get('gripper', 'tendon')}_sensor")
    with load_driver(args.driver, **dopts) as drv:
        sopts: dict[str, Any] = parse_options(args.sensor_opt)
        if args.sensor == "sim":
            sopts.setdefault("driver", drv)
        with load_sensor(args.sensor, **sopts) as sensor:
            bar = progress(total=args.presses, desc="presses", disable=bool(args.json))
            presses = record_presses(drv, sensor, args.presses, args.max_press,
                                     on_press=lambda _i: bar.update(1))
            bar.close()
            closes = []
            if args.closes:
                bar = progress(total=args.closes, desc="closes", disable=bool(args.json))
                closes = record_closes(drv, sensor, args.closes,
                                       on_close=lambda _i: bar.update(1))
                bar.close()
        gripper = str(getattr(drv, "gripper", dopts.get("gripper", "unknown")))
        unit = args.unit or str(dopts.get("gripper_unit", "unknown"))
    source = f"{args.presses} presses, {args.driver} driver, {args.sensor} sensor"
    comp = fit_compliance(presses, gripper=gripper, unit=unit, source=source)
    no_coupling = None
    if closes:
        try:
            coupling, splay = fit_grip_coupling(closes, comp.stiffness)
        except InvalidInputError as exc:
            no_coupling = str(exc)
        else:
            comp = dataclasses.replace(
                comp, grip_coupling=coupling, grip_press_effort=splay,
                source=f"{source}; {args.closes} closes at a standing lift")
    out = comp.save(Path(args.out))
    report = {"output": str(out), **comp.to_dict(), "no_grip_coupling": no_coupling,
              "travel_bound_8N_m": comp.travel_bound(8.0)}
    if args.json:
        emit_json(report)
        return 0
    print(f"{gripper} gripper, unit {unit}: {comp.stiffness:.0f} N/m over {comp.samples} "
          f"samples, residual {comp.residual_std:.2f} N, spread between presses "
          f"{comp.spread:.0%}")
    if no_coupling:
        print(f"no grip coupling (left at 0): {no_coupling}")
    elif closes:
        print(f"grip coupling {comp.grip_coupling:.1f} N per unit of gripper effort "
              f"(a straight press moves the effort by {comp.grip_press_effort:.4f} per N)")
    print(f"at most {1000 * comp.travel_bound(8.0):.1f} mm of travel past first contact "
          "keeps an 8 N press on the softest spring it allows")
    print(f"saved {out}")
    return 0
