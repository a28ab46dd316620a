"""Spatial trajectory (the paper's Fig. 6): an 8 cm square traced in contact, open loop and IBVS.

The gripper is closed so its fingertips meet and press as one contact, lowered onto the sensor
and held at the force while TracePath moves it around the square: open loop (joint path from the
probed image Jacobian, no feedback) or closed loop (IBVS on the estimated contact: the mean of the
fingertip pressure peaks, which for closed tips is their one contact). The
true path is the ground-truth centre of pressure, as the paper measured it with the sensor;
errors are its distances to the reference square on the surface.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from vpec_skills.experiments.common import (
    ReproduceConfig,
    finite,
    make_estimator,
    run_trials,
    sim_world,
    stats,
    trial_seed,
)
from vpec_skills.skills import SkillContext, TracePath, square
from vpec_skills.skills.points import polyline_distance
from vpec_skills.types import apply_homography

SCENE = "tendon_sensor"
MODES = ("open_loop", "ibvs")
GOAL_RMS_M = 0.003
FORCE = 2.0
MAX_POINTS = 600
LEARNED_JACOBIAN = "kinematic"
"""The image Jacobian of a run on the learned model, as the grasp's: probing it moves the
closed fingertips sideways at the press, where the bundled tendon model loses them (the reduced
square, seed 4501 of docs/notebook/learned-loop-ci-2026-12-23.md: no probe finished in 32 s)."""


@dataclass(frozen=True)
class TraceTrial:
    """One square traced in one mode."""

    estimator: str
    mode: str
    index: int
    seed: int
    side: float
    speed: float
    scene: str | None
    rate: float
    view: int
    width: int
    height: int
    variant: str = "light"
    models: tuple[tuple[str, str], ...] = ()
    latency: float | None = None
    sense: str = "fused"


def trials(cfg: ReproduceConfig, estimator: str) -> list[TraceTrial]:
    """``traj_trials`` runs per mode; the two modes share seeds (same start, same carpet)."""
    rate = cfg.rate_for("trajectory")
    return [TraceTrial(estimator, mode, k, trial_seed(cfg.seed, 6, k), cfg.traj_side,
                       cfg.traj_speed, cfg.scene, rate, cfg.view, cfg.width, cfg.height,
                       cfg.variant, cfg.models, cfg.latency, cfg.sense)
            for k in range(cfg.traj_trials) for mode in MODES]


def _thin(a: np.ndarray, n: int = MAX_POINTS) -> list[list[float]]:
    if len(a) > n:
        a = a[np.linspace(0, len(a) - 1, n).round().astype(int)]
    return [[float(x), float(y)] for x, y in a]


def run_trial(t: TraceTrial) -> dict[str, Any]:
    """Trace the square; true centre-of-pressure path and its error to the reference."""
    rng = np.random.default_rng(t.seed)
    x0 = 0.115 - t.side / 2 + float(rng.uniform(-0.004, 0.004))
    y0 = 0.0656 - t.side / 2 + float(rng.uniform(-0.004, 0.004))
    robot = {"x": x0, "y": y0, "height": 0.03, "gripper": 0.0}
    with sim_world(t.scene or SCENE, t.seed, t.rate, t.view, t.width, t.height,
                   robot=robot, latency=t.latency) as (drv, cam):
        est = make_estimator(t.estimator, drv, cam, t.variant, t.models)
        ctx = SkillContext(drv, cam, est, sense=t.sense)
        skill = TracePath(waypoints=square(t.side), units="m", force=FORCE, speed=t.speed,
                          open_loop=t.mode == "open_loop", point="fingertips",
                          jacobian=LEARNED_JACOBIAN if t.estimator == "vpecnet" else None,
                          timeout=20.0 + 8 * t.side / t.speed)
        r = skill.run(ctx)
        rec: dict[str, Any] = {"estimator": t.estimator, "mode": t.mode, "index": t.index,
                               "seed": t.seed, "status": str(r.status), "reason": str(r.reason),
                               "message": r.message.splitlines()[0] if r.message else "",
                               "frames": len(ctx.trace),
                               "latency_s": finite(getattr(drv, "latency", None))}
        for k in ("rms_error_px", "max_error_px", "gt_rms_error_m", "gt_max_error_m"):
            rec[f"skill_{k}"] = finite(r.metrics.get(k))
        path_px = skill.path_px
        H = ctx.last.frame.homography if ctx.last is not None else None
        rows = [row for row in r.trace if row.get("phase") == "trace"
                and row.get("gt_cop_x") is not None]
        if path_px is None or H is None or not rows:
            rec.update(completed=0.0, rms_m=None, max_m=None, ref_m=[], gt_m=[])
            return rec
        skill_ref = apply_homography(np.linalg.inv(H), path_px)
        ref = np.asarray(square(t.side), dtype=np.float64) + skill_ref[0]
        gt = np.array([[row["gt_cop_x"], row["gt_cop_y"]] for row in rows], dtype=np.float64)
        d = polyline_distance(gt, ref)
        d_skill = polyline_distance(gt, skill_ref)
        seg = np.linalg.norm(np.diff(ref, axis=0), axis=1)
        along = np.concatenate([[0.0], np.cumsum(seg)])
        dense = np.concatenate([np.linspace(ref[i], ref[i + 1], 50) for i in range(len(ref) - 1)])
        dense_s = np.concatenate([np.linspace(along[i], along[i + 1], 50)
                                  for i in range(len(ref) - 1)])
        nearest = np.argmin(np.linalg.norm(gt[:, None, :] - dense[None], axis=2), axis=1)
        progress_s = float(dense_s[nearest].max()) if len(nearest) else 0.0
        rec.update(
            gt_trace_force=float(np.mean([row["gt_force"] for row in rows])),
            completed=min(1.0, progress_s / max(float(along[-1]), 1e-9)) if r.succeeded
            else min(0.99, progress_s / max(float(along[-1]), 1e-9)),
            rms_m=float(np.sqrt(np.mean(d**2))),
            max_m=float(d.max()),
            end_error_m=float(np.linalg.norm(gt[-1] - ref[-1])),
            rms_vs_skill_path_m=float(np.sqrt(np.mean(d_skill**2))),
            skill_path_distortion_m=float(polyline_distance(skill_ref, ref).max()),
            ref_m=_thin(ref),
            skill_ref_m=_thin(skill_ref),
            gt_m=_thin(gt),
        )
        return rec


def summarise(records: list[dict[str, Any]]) -> dict[str, Any]:
    """RMS and max error per mode, and the goal check (IBVS <= 3 mm and < 1/3 of open loop)."""
    per: dict[str, Any] = {}
    for mode in MODES:
        mine = [r for r in records if r.get("mode") == mode]
        done = [r for r in mine if r.get("rms_m") is not None]
        per[mode] = {
            "runs": len(mine),
            "succeeded": sum(r.get("status") == "SUCCEEDED" for r in mine),
            "rms_m": stats([r["rms_m"] for r in done])["mean"],
            "max_m": stats([r["max_m"] for r in done])["max"],
            "completed": stats([r.get("completed", 0.0) for r in mine])["mean"],
            "failures": sorted({str(r.get("reason") or r.get("error")) for r in mine
                                if r.get("status") != "SUCCEEDED"}),
        }
    ol, cl = per["open_loop"]["rms_m"], per["ibvs"]["rms_m"]
    complete = per["ibvs"]["succeeded"] == per["ibvs"]["runs"] and per["ibvs"]["runs"] > 0
    meets = (cl is not None and ol is not None and complete and cl <= GOAL_RMS_M
             and cl < ol / 3.0)
    return {"per_mode": per, "goal_rms_m": GOAL_RMS_M, "ratio": (cl / ol) if cl and ol else None,
            "meets_goal": bool(meets)}


def _log(log_dir: str | None, est: str) -> str | None:
    return None if log_dir is None else f"{log_dir}/trials_trajectory_{est}.jsonl"


def run(cfg: ReproduceConfig, estimators: list[str], show_progress: bool = True,
        log_dir: str | None = None) -> dict[str, Any]:
    """Every run for each estimator, with its summary."""
    out: dict[str, Any] = {}
    for est in estimators:
        recs = run_trials(run_trial, trials(cfg, est), cfg.workers, f"trajectory [{est}]",
                          show_progress, _log(log_dir, est))
        out[est] = {"trials": recs, "summary": summarise(recs)}
    return out


def plot(result: dict[str, Any], path: str) -> None:
    """The reference square and the true centre-of-pressure paths, one panel per estimator."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    n = max(1, len(result))
    fig, axes = plt.subplots(1, n, figsize=(5.0 * n, 4.8), dpi=110, squeeze=False)
    colours = {"open_loop": "tab:blue", "ibvs": "tab:green"}
    try:
        for ax, (est, res) in zip(axes[0], result.items(), strict=False):
            drew_ref = False
            for r in res["trials"]:
                ref, gt = np.asarray(r.get("ref_m") or []), np.asarray(r.get("gt_m") or [])
                if len(ref) and not drew_ref:
                    ax.plot(ref[:, 0] * 100, ref[:, 1] * 100, "r-", linewidth=2, alpha=0.6,
                            label="reference")
                    drew_ref = True
                if len(gt):
                    rms = r.get("rms_m")
                    lab = f"{r['mode']} (RMS {rms * 1000:.1f} mm)" if rms is not None else r["mode"]
                    ax.plot(gt[:, 0] * 100, gt[:, 1] * 100, "-", color=colours.get(r["mode"]),
                            linewidth=1.2, label=lab)
                    ax.plot(gt[0, 0] * 100, gt[0, 1] * 100, "o", color=colours.get(r["mode"]))
            ax.set_aspect("equal")
            ax.set_xlabel("surface x (cm)")
            ax.set_ylabel("surface y (cm)")
            ax.set_title(f"true centre of pressure [{est}]")
            ax.grid(True, alpha=0.3)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7, loc="best")
            else:
                ax.text(0.5, 0.5, "no run reached tracing", ha="center", transform=ax.transAxes)
        fig.tight_layout()
        fig.savefig(path)
    finally:
        plt.close(fig)
