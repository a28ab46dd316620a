"""The simulator's commands. ``vpec sim``: render a scene to PNG files (image, ground-truth
pressure, overlay) plus JSON; probe an estimator in the skills' scenes (:mod:`vpec_sim.probe`).
``vpec data``: record the simulated capture campaign (:mod:`vpec_sim.campaign`), or sum one up."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from vpec_sim.probe import SURFACES, ProbeConfig, format_summary, plot_probe, run_probe
from vpec_skills.cli.base import Command, add_json_flag, emit_json
from vpec_skills.errors import InvalidInputError
from vpec_skills.utils import jsonable


def _viz() -> Any:
    try:
        from vpec_skills import viz

        return viz
    except ImportError:  # pragma: no cover - the core module is optional for this command
        return None


def _save(path: Path, rgb: np.ndarray) -> None:
    import cv2

    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), np.ascontiguousarray(rgb[..., ::-1])):
        raise InvalidInputError(f"cannot write {path}")


def _heat(p: np.ndarray, vmax: float | None) -> np.ndarray:
    viz = _viz()
    if viz is not None:
        out: np.ndarray = viz.heatmap(p, vmax)
        return out
    import cv2

    top = vmax or float(p.max(initial=0.0)) or 1.0
    g = (np.clip(p / top, 0, 1) * 255).astype(np.uint8)
    return np.ascontiguousarray(cv2.applyColorMap(g, cv2.COLORMAP_INFERNO)[..., ::-1])


def _overlay(img: np.ndarray, p: np.ndarray, vmax: float | None) -> np.ndarray:
    viz = _viz()
    if viz is not None:
        out: np.ndarray = viz.overlay(img, p, 0.6, vmax)
        return out
    heat = _heat(p, vmax).astype(np.float32)
    w = (p > 1.0)[..., None] * 0.6
    res: np.ndarray = np.clip(img * (1 - w) + heat * w, 0, 255).astype(np.uint8)
    return res


def snapshot(
    scene: str,
    out: Path,
    views: list[int] | None = None,
    width: int = 480,
    height: int = 384,
    force: float = 0.0,
    seed: int = 0,
    lighting: str | None = None,
    gripper: str | None = None,
) -> dict[str, Any]:
    """Render ``scene`` (optionally pressing to ``force`` N) and write PNGs + snapshot.json."""
    from vpec_sim.camera import SimCamera
    from vpec_sim.driver import SimDriver
    from vpec_sim.oracle import OracleEstimator

    drv = SimDriver(scene, seed=seed, gripper=gripper)
    w = drv.world
    reached = drv.press_until(force) if force > 0 else 0.0
    views = list(range(len(w.info.cameras))) if views is None else views
    cams = [SimCamera(drv, view=v, width=width, height=height, lighting=lighting) for v in views]
    est = OracleEstimator(drv)
    gt = drv.ground_truth()
    assert gt.pressure is not None
    vmax = max(float(gt.pressure.pressure.max(initial=0.0)), 1.0)
    out.mkdir(parents=True, exist_ok=True)
    _save(out / "pressure.png", _heat(gt.pressure.pressure[::-1], vmax))
    files = [str(out / "pressure.png")]
    doc_views = []
    for cam in cams:
        frame = cam.read()
        pimg = est.estimate(frame)
        name = cam.name
        _save(out / f"{name}_image.png", frame.image)
        _save(out / f"{name}_overlay.png", _overlay(frame.image, pimg.pressure, vmax))
        files += [str(out / f"{name}_image.png"), str(out / f"{name}_overlay.png")]
        doc_views.append(
            {
                "camera": name,
                "timestamp": frame.timestamp,
                "K": cam.K,
                "R": cam.R,
                "t": cam.t,
                "homography": frame.homography,
                "image_force_n": pimg.force,
            }
        )
    gt = drv.ground_truth()
    doc = {
        "scene": w.scene.name,
        "gripper": w.info.gripper,
        "sim_time": drv.sim_time,
        "force_n": gt.force,
        "requested_force_n": force,
        "reached_force_n": reached,
        "pressure_sum_n": gt.pressure.force if gt.pressure is not None else 0.0,
        "fingertips_m": gt.fingertips,
        "cop_m": gt.cop,
        "objects": gt.objects,
        "held": gt.held,
        "state": {
            "positions": drv.state().positions,
            "efforts": drv.state().efforts,
            "faults": sorted(drv.state().faults),
        },
        "views": doc_views,
        "files": files,
    }
    (out / "snapshot.json").write_text(json.dumps(doc, indent=2, default=jsonable))
    for cam in cams:
        cam.close()
    return doc


class SimCommand(Command):
    """Simulated world tools: render a scene snapshot, list scene presets."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        sub = parser.add_subparsers(dest="sim_command", metavar="ACTION")
        snap = sub.add_parser(
            "snapshot", help="render a scene to PNGs (image, pressure, overlay) + JSON"
        )
        snap.add_argument("--scene", default="tendon_sensor", help="preset name or YAML file")
        snap.add_argument("--out", required=True, type=Path, help="output directory")
        snap.add_argument("--view", default="all", help="camera index, or 'all' (default)")
        snap.add_argument("--width", type=int, default=480)
        snap.add_argument("--height", type=int, default=384)
        snap.add_argument(
            "--force",
            type=float,
            default=0.0,
            help="press the gripper down to this true force (N) first",
        )
        snap.add_argument("--seed", type=int, default=0)
        snap.add_argument("--lighting", choices=["both", "left", "right"], default=None)
        snap.add_argument("--gripper", choices=["tendon", "pneumatic"], default=None)
        add_json_flag(snap)
        pre = sub.add_parser("presets", help="list the built-in scene presets")
        add_json_flag(pre)
        pr = sub.add_parser(
            "probe", help="an estimator's force with the gripper held in the air and pressed "
            "(phantom rate, miss rate, force error; see vpec_sim.probe)"
        )
        pr.add_argument("--estimator", default="vpecnet", help="estimator plugin (default "
                        "vpecnet)")
        pr.add_argument("--estimator-opt", action="append", metavar="KEY=VALUE",
                        help="estimator option, e.g. model=tendon (repeatable)")
        pr.add_argument("--gripper", choices=["tendon", "pneumatic"], default="tendon")
        pr.add_argument("--heights", type=float, nargs="+", metavar="M",
                        default=list(ProbeConfig.heights_m), help="heights above the surface (m)")
        pr.add_argument("--forces", type=float, nargs="+", metavar="N",
                        default=list(ProbeConfig.forces_n), help="true forces to press to (N)")
        pr.add_argument("--surfaces", nargs="+", choices=list(SURFACES), default=list(SURFACES))
        pr.add_argument("--poses", type=int, default=ProbeConfig.poses,
                        help="positions / wrist angles / apertures per surface")
        pr.add_argument("--views", type=int, nargs="+", default=list(ProbeConfig.views))
        pr.add_argument("--seed", type=int, default=0)
        pr.add_argument("--out", type=Path, help="also write probe.json (every sample) and "
                        "probe.png here")
        add_json_flag(pr)
        rc = sub.add_parser(
            "record-calibration", help="record force-calibration episodes (press, slide, close "
            "as the skills do) as VPEC sequences for `vpec calibrate force`")
        rc.add_argument("--out", required=True, help="folder for the episodes")
        rc.add_argument("--gripper", choices=["tendon", "pneumatic"], default="tendon")
        rc.add_argument("--episodes", type=int, default=40)
        rc.add_argument("--seed", type=int, default=500000,
                        help="first world seed (keep apart from training and evaluation seeds)")
        rc.add_argument("--rate", type=float, default=12.0, help="camera rate (Hz)")
        rc.add_argument("--view", type=int, default=0, help="rig camera")
        rc.add_argument("--width", type=int, default=480)
        rc.add_argument("--height", type=int, default=384)
        add_json_flag(rc)

    def run(self, args: argparse.Namespace) -> int:
        from vpec_sim.scene import presets

        if args.sim_command == "record-calibration":
            return self._record_calibration(args)

        if args.sim_command == "presets":
            names = presets()
            if args.json:
                emit_json({"presets": names})
            else:
                print("\n".join(names))
            return 0
        if args.sim_command == "probe":
            return self._probe(args)
        if args.sim_command != "snapshot":
            raise InvalidInputError(
                "choose an action: vpec sim snapshot | presets | probe | record-calibration"
            )
        views = None if args.view == "all" else [int(args.view)]
        doc = snapshot(
            args.scene,
            args.out,
            views,
            args.width,
            args.height,
            args.force,
            args.seed,
            args.lighting,
            args.gripper,
        )
        if args.json:
            emit_json(doc)
        else:
            print(
                f"scene {doc['scene']} ({doc['gripper']}): force {doc['force_n']:.2f} N, "
                f"{len(doc['files'])} files in {args.out}"
            )
        return 0

    @staticmethod
    def _record_calibration(args: argparse.Namespace) -> int:
        from vpec_sim.calibration_recording import record_calibration

        rows = record_calibration(args.out, args.gripper, args.episodes, args.seed, args.rate,
                                  args.view, args.width, args.height,
                                  show_progress=not args.json)
        if args.json:
            emit_json({"out": args.out, "episodes": rows})
            return 0
        frames = sum(r["frames"] for r in rows)
        touch = sum(r["frames"] * r["contact_fraction"] for r in rows)
        print(f"{len(rows)} episodes, {frames} frames ({touch:.0f} in contact) in {args.out}")
        print(f"next: vpec calibrate force --model {args.gripper} --data {args.out} --out "
              f"{args.gripper}_calibrated.pt")
        return 0

    @staticmethod
    def _probe(args: argparse.Namespace) -> int:
        from vpec_skills.cli.base import parse_options
        from vpec_skills.registry import load_estimator, require, with_shared
        from vpec_skills.utils import progress

        require("vpec_skills.estimators", args.estimator)
        opts = parse_options(args.estimator_opt)
        cfg = ProbeConfig(gripper=args.gripper, heights_m=tuple(args.heights),
                          forces_n=tuple(sorted(args.forces)), surfaces=tuple(args.surfaces),
                          poses=args.poses, views=tuple(args.views), seed=args.seed)

        backends: list[str] = []

        def make(driver: Any, camera: Any) -> Any:
            kw = with_shared("vpec_skills.estimators", args.estimator, opts, driver=driver,
                             camera=camera)
            est = load_estimator(args.estimator, **kw)
            backends.append(str(getattr(est, "backend", "")))
            return est

        bar = progress(total=1, desc=f"probe {args.estimator}", unit="stop",
                       disable=True if args.json else None)

        def tick(done: int, total: int) -> None:
            bar.total = total
            bar.n = done
            bar.refresh()

        try:
            res = run_probe(make, cfg, progress=tick)
        finally:
            bar.close()
        doc = {**res.to_dict(), "estimator_backend": next((b for b in backends if b), None)}
        if args.out is not None:
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / "probe.json").write_text(json.dumps(doc, indent=2))
            plot_probe({args.estimator: res}, str(args.out / "probe.png"))
        if args.json:
            emit_json({k: v for k, v in doc.items() if k != "samples"})
        else:
            print(format_summary(args.estimator, res))
            if doc["estimator_backend"]:
                print(f"estimator: {args.estimator} on {doc['estimator_backend']}")
        return 0


class DataCommand(Command):
    """Data sets: `vpec data synth` records the simulated capture campaign; `info` sums one up
    (a campaign, or one sequence: was it closed cleanly?); `repair` closes a killed recording."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        from vpec_sim.campaign import FORCE_LEVELS, add_look_flags
        from vpec_skills.types import GRIPPERS

        sub = parser.add_subparsers(dest="data_cmd", required=True)
        s = sub.add_parser("synth", help="record the simulated capture campaign")
        s.add_argument("--gripper", choices=(*GRIPPERS, "both"), default="both")
        s.add_argument("--out", required=True, help="campaign folder")
        s.add_argument("--sequences", type=int, default=24, help="sequences per gripper")
        s.add_argument("--frames", type=int, default=30, help="time steps per sequence")
        s.add_argument("--stride", type=int, default=3, help="ticks (1/30 s) between frames")
        s.add_argument("--cameras", type=int, default=4, choices=(1, 2, 3, 4))
        s.add_argument("--width", type=int, default=480, help="camera image width (px)")
        s.add_argument("--height", type=int, default=384, help="camera image height (px)")
        s.add_argument("--workers", type=int, default=1)
        s.add_argument("--seed", type=int, default=0)
        s.add_argument("--test-fraction", type=float, default=0.2)
        add_look_flags(s)
        s.add_argument("--force-levels", nargs="+", choices=FORCE_LEVELS,
                       default=list(FORCE_LEVELS),
                       help="force levels the sequences cycle through (default: all three)")
        s.add_argument("--resume", action="store_true", help="keep finished sequences")
        add_json_flag(s)
        i = sub.add_parser("info", help="sequences and frames of a campaign folder, or one "
                           "sequence and whether it was closed cleanly")
        i.add_argument("out")
        add_json_flag(i)
        rp = sub.add_parser("repair", help="turn a killed recording into a finished sequence")
        rp.add_argument("out", metavar="PATH")
        add_json_flag(rp)

    def run(self, args: argparse.Namespace) -> int:
        from vpec_skills.data.sequence import is_recording

        if args.data_cmd == "repair" or (args.data_cmd == "info" and is_recording(args.out)):
            return self._sequence(args)
        if args.data_cmd == "info":
            return self._info(args)
        return self._synth(args)

    @staticmethod
    def _sequence(args: argparse.Namespace) -> int:
        from vpec_skills.data.sequence import describe, repair, sequence_info

        seq = repair(args.out) if args.data_cmd == "repair" else sequence_info(args.out)
        if args.json:
            emit_json(seq)
        else:
            print(describe(seq))
        return 0

    @staticmethod
    def _info(args: argparse.Namespace) -> int:
        from vpec_sim.campaign import campaign_info

        info = campaign_info(args.out)
        if args.json:
            emit_json(info)
        else:
            for k, v in sorted(info["parts"].items()):
                print(
                    f"{k:<18} {v['sequences']:>4} sequences {v['frames']:>6} frames "
                    f"{v['images']:>7} images"
                )
            if info["unfinished"]:
                print(f"unfinished (killed; --resume redoes them): "
                      f"{', '.join(info['unfinished'])}")
        return 0

    @staticmethod
    def _synth(args: argparse.Namespace) -> int:
        from vpec_sim.campaign import CampaignConfig, look_kwargs, run_campaign
        from vpec_skills.types import GRIPPERS

        grippers = list(GRIPPERS) if args.gripper == "both" else [args.gripper]
        cfg = CampaignConfig(
            out=args.out,
            grippers=grippers,
            sequences=args.sequences,
            frames=args.frames,
            stride=args.stride,
            cameras=args.cameras,
            width=args.width,
            height=args.height,
            workers=args.workers,
            seed=args.seed,
            test_fraction=args.test_fraction,
            **look_kwargs(args),
            force_levels=tuple(args.force_levels),
            resume=args.resume,
            show_progress=not args.json,
        )
        res = run_campaign(cfg)
        if args.json:
            emit_json(res)
        else:
            print(
                f"{res['recorded']} sequences recorded ({res['skipped']} kept) in {res['out']}: "
                f"{res['train']} train / {res['test']} test"
            )
        return 0
