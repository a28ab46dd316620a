"""Grasping (the paper's Table II): the 11 small objects, random pose, plain table, hold 5 s.

Each trial puts one object at a random position and orientation on the plain table (no sensor),
in a 4 x 3 cm region 1.5-4.5 cm in front of the gripper (on the camera's side, so the gripper
does not hide it), reads the gripper closed on nothing in the air (the held check's reference,
:func:`~vpec_skills.skills.held.measure_empty_close`), finds the object with the ``color``
detector (``truth``, the world's poses, only when asked for by name, and the headline then says
so), and runs GraspSmallObject. Success = the skill holds it up for 5 s *and* the world agrees
the gripper holds it; an actuator over its effort limit is a failure (the skill's guard stops
the trial).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from vpec_skills.experiments.common import (
    TABLE_II,
    ReproduceConfig,
    finite,
    make_estimator,
    run_trials,
    sim_world,
    trial_seed,
)
from vpec_skills.interfaces import Camera, ObjectDetector, PressureEstimator, RobotDriver
from vpec_skills.registry import load_detector, load_plugin_class, with_shared
from vpec_skills.skills import GraspSmallObject, SkillContext
from vpec_skills.skills.grasp import GraspParams
from vpec_skills.skills.held import EmptyClose, measure_empty_close
from vpec_skills.types import Frame, apply_homography

SCENE = "tendon_table"
START = (0.1156, 0.0656)
"""Where the gripper starts, above the table (surface m)."""
START_HEIGHT = 0.02
PLACE_X = (-0.02, 0.02)
PLACE_Y = (0.015, 0.045)
"""Object placement relative to the start point (m)."""
GOAL_SUCCESSES = 105
PAPER_SUCCESSES = sum(v[1] for v in TABLE_II.values())


def detector_for(kind: str, driver: RobotDriver, name: str = "color") -> ObjectDetector:
    """The detector ``name``: ``color`` with the object's preset, ``truth`` told the object's
    label; any other plugin with the driver where it takes one. One that fails to load raises
    (:class:`~vpec_skills.errors.PluginError` naming it): a grasping score is never reached
    with a stand-in."""
    known: dict[str, dict[str, Any]] = {"color": {"preset": kind}, "truth": {"labels": [kind]}}
    opts = known.get(name, {})
    return load_detector(name, **with_shared("vpec_skills.detectors", name, opts, driver=driver))


class GraspRig(NamedTuple):
    """A laid grasping table, ready for the grasp (see :func:`grasp_table`)."""

    driver: RobotDriver
    camera: Camera
    estimator: PressureEstimator
    detector: ObjectDetector
    empty: EmptyClose
    """The gripper closed on nothing in the air: the held check's reference."""


@contextlib.contextmanager
def grasp_table(kind: str, objects: list[dict[str, Any]], scene: str, seed: int, rate: float,
                view: int, width: int, height: int, latency: float | None, estimator: str,
                detector: str, variant: str = "light", models: tuple[tuple[str, str], ...] = ()
                ) -> Iterator[GraspRig]:
    """A fresh sim world with ``objects`` (dicts of ``kind``, ``x``, ``y``, ``yaw``) on the
    plain table and the gripper open for ``kind`` above :data:`START`, its estimate, the empty
    close read, and the detector for ``kind``; closed afterwards. One piece for every
    experiment that grasps, so each lays its table and readies the rig the same way."""
    overrides: dict[str, Any] = {
        "sensor": False,
        "objects": objects,
        "robot": {"x": START[0], "y": START[1], "height": START_HEIGHT,
                  "gripper": aperture_for(kind)},
    }
    with sim_world(scene, seed, rate, view, width, height, latency=latency,
                   **overrides) as (drv, cam):
        est = make_estimator(estimator, drv, cam, variant, models)
        empty = measure_empty_close(drv, GraspParams().close_aperture or 0.0, cam)
        yield GraspRig(drv, cam, est, detector_for(kind, drv, detector), empty)


def check_detector(cfg: ReproduceConfig) -> None:
    """Load the grasp's detector for each object before any trial runs, so one that fails to
    load stops the run at once with the error naming it (not one error per trial).

    Raises:
        PluginError: the plugin is not installed, fails to import or rejects its options.
    """
    if cfg.detector == "color":
        for kind in cfg.grasp_objects:
            load_detector("color", preset=kind).close()
    else:
        load_plugin_class("vpec_skills.detectors", cfg.detector)


def _detection_error(det: ObjectDetector, frame: Frame, label: str, xy: tuple[float, float]
                     ) -> float | None:
    """Pixels between the detector's centroid and the true object position (None = missed)."""
    found = [d for d in det.detect(frame) if d.label == label]
    if not found or frame.homography is None:
        return None
    uv = apply_homography(frame.homography, [list(xy)])[0]
    return float(np.hypot(found[0].centroid[0] - uv[0], found[0].centroid[1] - uv[1]))


def aperture_for(kind: str) -> float:
    """Open the fingertips wider than the object's width (paper's L x W x H) with margin;
    5 cm for a kind not in Table II."""
    if kind not in TABLE_II:
        return 0.05
    dims = [float(v) for v in TABLE_II[kind][0].split(" x ")]
    width = min(dims[0], dims[1]) / 1000.0
    return float(min(0.08, max(0.045, width + 0.025)))


@dataclass(frozen=True)
class GraspTrial:
    """One grasp of one object."""

    estimator: str
    kind: str
    index: int
    seed: int
    scene: str | None
    rate: float
    view: int
    width: int
    height: int
    timeout: float = 75.0
    variant: str = "light"
    models: tuple[tuple[str, str], ...] = ()
    max_force: float = 8.0
    latency: float | None = None
    sense: str = "fused"
    detector: str = "color"
    grasp: tuple[tuple[str, Any], ...] = ()
    """:class:`GraspParams` fields set for this trial, over the protocol's."""


def trials(cfg: ReproduceConfig, estimator: str) -> list[GraspTrial]:
    """``grasp_trials`` per object, objects interleaved (a stopped run covers them evenly);
    object poses are shared across estimators (same seeds)."""
    rate = cfg.rate_for("grasping")
    n = cfg.grasp_trials
    if estimator == "oracle" and cfg.estimator != "oracle" and cfg.oracle_grasp_trials is not None:
        n = min(n, cfg.oracle_grasp_trials)
    return [GraspTrial(estimator, kind, k, trial_seed(cfg.seed, 8, oi, k), cfg.scene, rate,
                       cfg.view, cfg.width, cfg.height, cfg.grasp_timeout, cfg.variant,
                       models=cfg.models, latency=cfg.latency,
                       sense=cfg.sense, detector=cfg.detector)
            for k in range(n) for oi, kind in enumerate(cfg.grasp_objects)]


LEARNED_FORCE = 5.0
"""The press (N) of a grasp on the learned model, with the kinematic Jacobian: at 3 N the
bundled tendon model shows no fingertip on the table, and a probe's base move slides the tips
where it loses them (as ``vpec run grasp``)."""
LEARNED_CLOSE_FORCE = 3.0
"""The press (N) while closing, as ``vpec run grasp``."""


def run_trial(t: GraspTrial) -> dict[str, Any]:
    """Place the object, grasp it, judge the outcome with the world's ground truth."""
    rng = np.random.default_rng(t.seed)
    ox = START[0] + float(rng.uniform(*PLACE_X))
    oy = START[1] + float(rng.uniform(*PLACE_Y))
    yaw = float(rng.uniform(0, 2 * math.pi))
    ap = aperture_for(t.kind)
    objects = [{"kind": t.kind, "x": ox, "y": oy, "yaw": yaw}]
    with grasp_table(t.kind, objects, t.scene or SCENE, t.seed, t.rate, t.view, t.width,
                     t.height, t.latency, t.estimator, t.detector, t.variant,
                     t.models) as (drv, cam, est, det, empty):
        det_err = _detection_error(det, cam.read(), t.kind, (ox, oy))
        ctx = SkillContext(drv, cam, est, detector=det, sense=t.sense)
        learned: dict[str, Any] = {"force": LEARNED_FORCE, "close_force": LEARNED_CLOSE_FORCE,
                   "jacobian": "kinematic"} if t.estimator == "vpecnet" else {}
        skill = GraspSmallObject(det, label=t.kind, hold_time=5.0, timeout=t.timeout,
                                 open_aperture=ap, max_force=t.max_force, empty_close=empty,
                                 **{**learned, **dict(t.grasp)})
        r = skill.run(ctx)
        truth = ctx.last.truth if ctx.last is not None else None
        held = bool(truth.held.get(t.kind)) if truth is not None else None
        z = finite(truth.objects[t.kind][2]) if truth is not None and t.kind in truth.objects \
            else None
        success = r.succeeded and bool(held)
        if success:
            reason = "OK"
        elif r.succeeded:
            reason = "NOT_HELD_GT"
        else:
            reason = str(r.reason)
        efforts = [row.get("faults") for row in r.trace if row.get("faults")]
        return {
            "estimator": t.estimator, "object": t.kind, "index": t.index, "seed": t.seed,
            "object_pose": [ox, oy, yaw], "success": success, "reason": reason,
            "skill_status": str(r.status), "skill_reason": str(r.reason),
            "message": r.message.splitlines()[0] if r.message else "",
            "phase_reached": r.metrics.get("phase_reached"), "gt_held": held, "gt_object_z": z,
            "attempts": r.metrics.get("attempts"),
            "held_evidence": r.metrics.get("held_evidence"),
            "close_grip": r.metrics.get("close_grip"),
            "close_stuck_frames": r.metrics.get("close_stuck_frames"),
            "wrist_turns": r.metrics.get("wrist_turns", 0),
            "blind_steps": r.metrics.get("blind_steps", 0),
            "servo_error_px": finite(r.metrics.get("servo_error_px")),
            "detection_error_px": det_err,
            "faults": sorted({f for fs in efforts for f in str(fs).split(",") if f}),
            "duration": finite(r.duration), "frames": len(ctx.trace), "detector": t.detector,
            "latency_s": finite(getattr(drv, "latency", None)),
        }


def summarise(records: list[dict[str, Any]], objects: tuple[str, ...], trials_each: int
              ) -> dict[str, Any]:
    """Successes per object with failure reasons, the total, and the goal check."""
    per: dict[str, Any] = {}
    for kind in objects:
        mine = [r for r in records if r.get("object") == kind]
        reasons: dict[str, int] = {}
        for r in mine:
            if not r.get("success"):
                key = str(r.get("reason") or r.get("error") or "ERROR")
                reasons[key] = reasons.get(key, 0) + 1
        per[kind] = {"dims_mm": TABLE_II[kind][0], "successes": sum(bool(r.get("success"))
                                                                   for r in mine),
                     "trials": len(mine), "paper": TABLE_II[kind][1], "failures": reasons}
    total = sum(v["successes"] for v in per.values())
    first = sum(bool(r.get("success")) and r.get("attempts", 1) == 1
                for r in records if r.get("object") in per)
    n = sum(v["trials"] for v in per.values())
    full = len(objects) == len(TABLE_II) and all(v["trials"] >= max(trials_each, 10)
                                                 for v in per.values())
    detectors = sorted({str(r.get("detector")) for r in records if r.get("detector")})
    return {"per_object": per, "successes": total, "first_close_successes": first, "trials": n,
            "rate": total / n if n else None, "goal": GOAL_SUCCESSES if full else None,
            "meets_goal": (total >= GOAL_SUCCESSES) if full else None,
            "paper_successes": PAPER_SUCCESSES, "detectors": detectors}


def _log(log_dir: str | None, est: str) -> str | None:
    return None if log_dir is None else f"{log_dir}/trials_grasping_{est}.jsonl"


def run(cfg: ReproduceConfig, estimators: list[str], show_progress: bool = True,
        log_dir: str | None = None) -> dict[str, Any]:
    """Every grasp trial for each estimator, with its summary."""
    out: dict[str, Any] = {}
    for est in estimators:
        todo = trials(cfg, est)
        recs = run_trials(run_trial, todo, cfg.workers, f"grasping [{est}]",
                          show_progress, _log(log_dir, est))
        each = len(todo) // max(1, len(cfg.grasp_objects))
        out[est] = {"trials": recs, "summary": summarise(recs, cfg.grasp_objects, each)}
    return out


def plot(result: dict[str, Any], path: str) -> None:
    """Successes per object, per estimator, beside the paper's."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    objs = list(next(iter(result.values()))["summary"]["per_object"]) if result else []
    fig, ax = plt.subplots(figsize=(9, 4), dpi=110)
    try:
        x = np.arange(len(objs))
        series = [("paper", [TABLE_II[o][1] / 10 for o in objs], "tab:gray")]
        for k, (est, res) in enumerate(result.items()):
            per = res["summary"]["per_object"]
            series.append((est, [per[o]["successes"] / max(per[o]["trials"], 1) for o in objs],
                           {"vpecnet": "tab:green", "oracle": "tab:blue"}.get(est, f"C{k + 3}")))
        w = 0.8 / len(series)
        for i, (name, vals, c) in enumerate(series):
            ax.bar(x + (i - (len(series) - 1) / 2) * w, vals, w, label=name, color=c)
        ax.set_xticks(x, [o.replace("_", " ") for o in objs], rotation=30, ha="right", fontsize=8)
        ax.set_ylabel("success rate")
        ax.set_ylim(0, 1.05)
        ax.set_title("Grasping small objects: success per object")
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(path)
    finally:
        plt.close(fig)
