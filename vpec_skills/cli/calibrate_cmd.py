"""``vpec calibrate``: find a ChArUco board lying on the surface and save the camera calibration
(intrinsics, pose, surface -> image homography) that cameras, estimators and skills load."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from vpec_skills.cli.base import Command, add_json_flag, emit_json, parse_options
from vpec_skills.cli.compliance_calibrate import add_compliance_arguments
from vpec_skills.errors import CalibrationError, InvalidInputError
from vpec_skills.types import UInt8Array


def read_image(path: str | Path) -> UInt8Array:
    """An image file as RGB uint8, or a clear error."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise InvalidInputError(f"cannot read image {path} (missing, or not an image)")
    return np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))


def _board_arg(text: str) -> tuple[int, int]:
    try:
        a, b = text.lower().split("x")
        return int(a), int(b)
    except ValueError:
        raise argparse.ArgumentTypeError(f"board must look like 5x3, got {text!r}") from None


def _intrinsics(args: argparse.Namespace) -> tuple[Any, Any]:
    if args.intrinsics:
        p = Path(args.intrinsics)
        try:
            doc = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise CalibrationError(f"cannot read intrinsics {p}: {exc}") from exc
        entry = doc.get("camera", doc) if isinstance(doc, dict) else None
        if not isinstance(entry, dict) or "K" not in entry:
            raise CalibrationError(f"{p} holds no intrinsics (a 'K' matrix)")
        return np.asarray(entry["K"], np.float64), np.asarray(entry.get("dist", [0] * 5), float)
    if args.fx is not None:
        if None in (args.fy, args.cx, args.cy):
            raise InvalidInputError("--fx needs --fy, --cx and --cy too")
        K = np.array([[args.fx, 0, args.cx], [0, args.fy, args.cy], [0, 0, 1.0]])
        return K, np.asarray(args.dist or [0.0] * 5, np.float64)
    return None, None


def _grab(name: str, options: dict[str, Any], skip: int) -> UInt8Array:
    from vpec_skills.registry import load_camera

    with load_camera(name, **options) as cam:
        frame = cam.read()
        for _ in range(skip):
            frame = cam.read()
    return frame.image


def add_force_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``vpec calibrate force``."""
    g = parser.add_argument_group("force calibration (vpec calibrate force ...)")
    g.add_argument("--model", help="the estimator's model: a bundled one by gripper or a path")
    g.add_argument("--estimator", default="vpecnet", help="estimator plugin (default vpecnet)")
    g.add_argument("--estimator-opt", action="append", metavar="KEY=VALUE",
                   help="estimator option (repeatable)")
    g.add_argument("--data", nargs="+", metavar="REC",
                   help="recordings: sequence folders or folders holding them")
    g.add_argument("--camera-index", type=int, help="use only this camera of each sequence")
    g.add_argument("--out", help="where to write: a .pt checkpoint carrying the calibration "
                   "(vpecnet) or a .json calibration")
    g.add_argument("--plot", help="the estimated against true force picture (default: next to "
                   "--out, .png)")


class CalibrateCommand(Command):
    """Calibrate a camera (ChArUco board on the surface), or an estimator's force (``force``).

    ``vpec calibrate IMAGE -o cam.json`` saves a camera's intrinsics and homography.
    ``vpec calibrate force --model M --data REC --out M2.pt`` fits the estimated -> true force
    map of estimator model M on recording REC (``vpec record`` with a pressure sensor, or
    ``vpec sim record-calibration``) and writes M2, the model carrying it.
    ``vpec calibrate compliance --driver sim --out unit.json`` presses the fingertips on a
    pressure sensor and fits the unit's spring for the fused force sense.
    """

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        src = parser.add_argument_group("board image")
        src.add_argument("image", nargs="?",
                         help="image of the board lying on the surface, or the word 'force' "
                         "or 'compliance'")
        src.add_argument("--camera", help="grab the image from this camera plugin instead")
        src.add_argument("--camera-option", action="append", metavar="KEY=VALUE",
                         help="camera plugin option (repeatable), e.g. source=0")
        src.add_argument("--skip", type=int, default=10,
                         help="frames to drop before grabbing (auto exposure settles)")
        intr = parser.add_argument_group("intrinsics (else guessed from --hfov, with a warning)")
        intr.add_argument("--intrinsics", help="JSON with K (and dist): an earlier calibration")
        intr.add_argument("--intrinsics-images", nargs="+", default=[], metavar="IMAGE",
                          help="more board views at several tilts to calibrate intrinsics")
        intr.add_argument("--fx", type=float)
        intr.add_argument("--fy", type=float)
        intr.add_argument("--cx", type=float)
        intr.add_argument("--cy", type=float)
        intr.add_argument("--dist", type=float, nargs="+", metavar="K",
                          help="distortion k1 k2 p1 p2 [k3]")
        intr.add_argument("--hfov", type=float, default=65.0,
                          help="horizontal field of view (deg) assumed without intrinsics")
        board = parser.add_argument_group("board (default: VPEC's reference board)")
        board.add_argument("--board", type=_board_arg, default=(5, 3), metavar="NxM",
                           help="squares along x and y (default 5x3)")
        board.add_argument("--square-mm", type=float, default=33.295)
        board.add_argument("--marker-mm", type=float, default=25.35)
        board.add_argument("--dictionary", default="DICT_4X4_1000")
        board.add_argument("--legacy", action="store_true", help="OpenCV's pre-4.6 board layout")
        surf = parser.add_argument_group("surface frame (default: the board's own frame)")
        surf.add_argument("--surface-offset-mm", type=float, nargs=2, default=(0.0, 0.0),
                          metavar=("X", "Y"),
                          help="where the board's origin lies in the surface frame (mm)")
        surf.add_argument("--surface-angle-deg", type=float, default=0.0,
                          help="the board's x axis angle in the surface frame (deg)")
        parser.add_argument("-o", "--output", help="camera calibration JSON to write")
        parser.add_argument("--overlay", help="also save the image with the detection drawn")
        add_force_arguments(parser)
        add_compliance_arguments(parser)
        add_json_flag(parser)

    def run(self, args: argparse.Namespace) -> int:
        from vpec_skills.calibration import (
            CharucoBoard,
            calibrate,
            draw_detection,
            save_calibration,
            surface_transform,
        )

        if args.image == "force":
            from vpec_skills.cli.force_calibrate import run_force_calibration

            return run_force_calibration(args)
        if args.image == "compliance":
            from vpec_skills.cli.compliance_calibrate import run_compliance_calibration

            return run_compliance_calibration(args)
        if args.output is None:
            raise InvalidInputError("give -o/--output, the calibration JSON to write")
        if bool(args.image) == bool(args.camera):
            raise InvalidInputError("give either an IMAGE or --camera NAME (not both)")
        board = CharucoBoard(
            squares_x=args.board[0], squares_y=args.board[1], square_m=args.square_mm / 1000.0,
            marker_m=args.marker_mm / 1000.0, dictionary=args.dictionary, legacy=args.legacy,
        )
        if args.image:
            image = read_image(args.image)
        else:
            image = _grab(args.camera, parse_options(args.camera_option), max(0, args.skip))
        K, dist = _intrinsics(args)
        extra = [read_image(p) for p in args.intrinsics_images]
        S = surface_transform(
            (args.surface_offset_mm[0] / 1000.0, args.surface_offset_mm[1] / 1000.0),
            math.radians(args.surface_angle_deg),
        )
        res = calibrate(image, board, K=K, dist=dist, intrinsics_images=extra,
                        surface_from_board=S, hfov_deg=args.hfov)
        path = save_calibration(args.output, res)
        if args.overlay:
            cv2.imwrite(args.overlay, cv2.cvtColor(draw_detection(image, res), cv2.COLOR_RGB2BGR))
        if args.json:
            emit_json({"output": str(path), **res.summary()})
            return 0
        for w in res.warnings:
            print(f"warning: {w}", file=sys.stderr)
        d = res.detection
        print(f"board: {d.count} corners, {d.markers} markers in a {d.image_size[0]} x "
              f"{d.image_size[1]} image")
        print(f"intrinsics: {res.intrinsics_source}"
              + (f" (RMS {res.intrinsics_rms_px:.3f} px)" if res.intrinsics_rms_px else ""))
        print(f"reprojection error: {res.reprojection_error_px:.3f} px RMS, "
              f"{res.max_error_px:.3f} px max; homography fit {res.homography_error_px:.3f} px")
        if res.calibration.tvec is not None:
            print(f"camera distance to the board: {np.linalg.norm(res.calibration.tvec):.3f} m")
        print(f"saved {path}")
        return 0
