"""``vpec calibrate force``: fit an estimator's force calibration on a recording and keep it."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from vpec_skills.cli.base import emit_json, parse_options
from vpec_skills.data import SequenceReader, find_sequences
from vpec_skills.errors import InvalidInputError
from vpec_skills.force_calibration import (
    ForceCalibration,
    calibration_report,
    fit_force_calibration,
)
from vpec_skills.interfaces import PressureEstimator
from vpec_skills.types import FloatArray
from vpec_skills.utils import progress

BATCH = 16


def recording_pairs(
    estimator: PressureEstimator,
    sequences: list[Path],
    camera: int | None = None,
    show_progress: bool = True,
) -> tuple[FloatArray, FloatArray]:
    """Per frame and camera, the estimator's raw total force and the sensor's (N)."""
    est: list[float] = []
    true: list[float] = []
    saved = estimator.force_calibration
    estimator.force_calibration = None
    try:
        for path in progress(sequences, desc="calibrate force", unit="seq",
                             disable=None if show_progress else True):
            reader = SequenceReader(path)
            cams = range(reader.num_cameras) if camera is None else [camera]
            for c in cams:
                if not 0 <= c < reader.num_cameras:
                    raise InvalidInputError(
                        f"{path} has {reader.num_cameras} camera(s); no camera index {c}")
                for start in range(0, len(reader), BATCH):
                    ts = range(start, min(len(reader), start + BATCH))
                    frames = [reader.frame(t, c) for t in ts]
                    est += [p.force for p in estimator.estimate_batch(frames)]
                    true += [reader.sensor_frame(t).force for t in ts]
    finally:
        estimator.force_calibration = saved
    return np.asarray(est), np.asarray(true)


def plot_calibration(cal: ForceCalibration, est: FloatArray, true: FloatArray, path: Path) -> None:
    """Raw and calibrated estimates against the true force, with the fitted spread."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 4.2))
    top = float(max(np.max(true, initial=1.0), np.max(est, initial=1.0))) * 1.05
    cal_est = np.array([cal.apply(v) for v in est])
    ax[0].scatter(true, est, s=3, alpha=0.3, label="raw estimate")
    ax[0].scatter(true, cal_est, s=3, alpha=0.3, label="calibrated")
    ax[0].plot([0, top], [0, top], "k--", lw=1)
    ax[0].set(xlabel="true force (N)", ylabel="estimated force (N)", xlim=(0, top),
              ylim=(0, top), title="estimate against the sensor")
    ax[0].legend(loc="upper left", markerscale=4)
    grid = np.linspace(0, max(cal.estimated[-1], 1.0), 100)
    ax[1].plot(grid, [cal.apply(v) for v in grid], label="map: estimated -> true")
    f = np.linspace(0, max(cal.spread_force[-1], 1.0), 100)
    ax[1].plot(f, [cal.std(v) for v in f], label="spread (1 sd) at calibrated force")
    ax[1].set(xlabel="force (N)", ylabel="N", title=f"calibration ({cal.frames} frames)")
    ax[1].legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_force_calibration(args: argparse.Namespace) -> int:
    """``vpec calibrate force``: pairs from the recording, the fit, the model that carries it."""
    from vpec_skills.registry import load_estimator

    if not args.data or not args.out:
        raise InvalidInputError("vpec calibrate force needs --data REC and --out PATH")
    sequences = [s for d in args.data for s in find_sequences(d)]
    if not sequences:
        raise InvalidInputError(f"no VPEC sequences under {', '.join(args.data)}")
    options: dict[str, Any] = parse_options(args.estimator_opt)
    if args.model:
        options["model"] = args.model
    estimator = load_estimator(args.estimator, **options)
    est, true = recording_pairs(estimator, sequences, args.camera_index, not args.json)
    source = f"{len(sequences)} sequence(s) under {', '.join(args.data)}"
    cal = fit_force_calibration(est, true, source=source)
    out = estimator.save_force_calibration(cal, args.out)
    plot = Path(args.plot) if args.plot else out.with_suffix(".png")
    plot_calibration(cal, est, true, plot)
    np.savez_compressed(out.with_name(out.stem + "_pairs.npz"), estimated=est, true=true)
    report = {"output": str(out), "plot": str(plot), "sequences": len(sequences),
              **calibration_report(cal, est, true), "calibration": cal.to_dict()}
    if args.json:
        emit_json(report)
        return 0
    print(f"frames in contact: {report['frames']} of {len(est)} ({len(sequences)} sequences); "
          f"missed touches {report['missed_frames']}, phantoms {report['phantom_frames']}")
    print(f"mean abs error: raw {report['raw_mae']:.3f} N -> calibrated "
          f"{report['calibrated_mae']:.3f} N (bias {report['raw_bias']:+.3f} -> "
          f"{report['calibrated_bias']:+.3f} N)")
    for f in (1.0, 2.0, 3.0, 4.0, 5.0):
        inv = float(np.interp(f, cal.true, cal.estimated))
        print(f"  true {f:.0f} N reads {inv:.2f} N raw; spread {cal.std(f):.2f} N")
    print(f"saved {out} and {plot}")
    return 0
