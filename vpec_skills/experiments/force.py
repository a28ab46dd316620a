"""Force control (the paper's Fig. 5): MakeContact to a target force, truth read when it says so.

Each trial starts the gripper 3-5 cm above the sensor at a random spot, runs MakeContact with one
camera, and reads the world's true normal force on the frame the skill reports the target. A
0 N target is "first contact": the trial ends on the first frame the skill reports contact.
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
from vpec_skills.skills import MakeContact, SkillContext, Status
from vpec_skills.types import FloatArray, apply_homography

SCENE = "tendon_sensor"
CENTRE = (0.1156, 0.0656)
"""Middle of the sensor (surface m)."""

APPROACH_SPEED = 0.003
"""MakeContact's approach (m/s) in these trials: at 12 Hz each frame of approach adds up to
2,000 N/m x v / 12 to the first frame in contact, 0.5 N at 3 mm/s (1.7 N at the skill's
default 1 cm/s), and the 0 N target is that frame."""
GOAL_MAE = 0.3
NO_CONTACT_N = 0.05
"""A reported target with less true force than this was reported in the air."""
SETTLED_S = 0.6
"""The settled press: the frames of the last 0.6 s up to the one the skill reports its target
on (MakeContact's settle time)."""


@dataclass(frozen=True)
class ForceTrial:
    """One MakeContact trial."""

    estimator: str
    target: float
    index: int
    seed: int
    scene: str | None
    rate: float
    view: int
    width: int
    height: int
    variant: str = "light"
    timeout: float = 30.0
    models: tuple[tuple[str, str], ...] = ()
    latency: float | None = None
    sense: str = "fused"


def trials(cfg: ReproduceConfig, estimator: str) -> list[ForceTrial]:
    """The trials for one estimator: ``force_trials`` per target, the targets interleaved."""
    out = []
    rate = cfg.rate_for("force")
    for k in range(cfg.force_trials):
        for ti, target in enumerate(cfg.force_targets):
            out.append(ForceTrial(estimator, float(target), k, trial_seed(cfg.seed, 5, ti, k),
                                  cfg.scene, rate, cfg.view, cfg.width, cfg.height, cfg.variant,
                                  cfg.force_timeout, cfg.models, cfg.latency, cfg.sense))
    return out


def run_trial(t: ForceTrial) -> dict[str, Any]:
    """Run one trial; the true force when the skill reports its target (or first contact)."""
    rng = np.random.default_rng(t.seed)
    height = float(rng.uniform(0.03, 0.05))
    x = CENTRE[0] + float(rng.uniform(-0.015, 0.015))
    y = CENTRE[1] + float(rng.uniform(-0.01, 0.01))
    robot = {"x": x, "y": y, "height": height, "gripper": 0.04}
    scene = t.scene or SCENE
    with sim_world(scene, t.seed, t.rate, t.view, t.width, t.height, robot=robot,
                   latency=t.latency) as (drv, cam):
        est = make_estimator(t.estimator, drv, cam, t.variant, t.models)
        ctx = SkillContext(drv, cam, est, sense=t.sense)
        rec: dict[str, Any] = {"estimator": t.estimator, "target": t.target, "index": t.index,
                               "seed": t.seed, "start_height": height}
        if t.target <= 0.0:
            skill = MakeContact(target_force=1.0, timeout=t.timeout,
                                approach_speed=APPROACH_SPEED)
            skill.start(ctx)
            while skill.tick() is Status.RUNNING and skill.phase != "regulate":
                pass
            obs = ctx.last
            reported = skill.phase == "regulate"
            skill.cancel()
            rec.update(status="SUCCEEDED" if reported else "FAILED",
                       reason="OK" if reported else str(skill.result.reason if skill.result
                                                        else "NO_CONTACT"),
                       est_force=finite(obs.state.force) if obs else None,
                       gt_force=finite(obs.truth.force) if obs and obs.truth else None,
                       time=finite(obs.t) if obs else None)
        else:
            r = MakeContact(target_force=t.target, timeout=t.timeout,
                            approach_speed=APPROACH_SPEED).run(ctx)
            rec.update(status=str(r.status), reason=str(r.reason),
                       est_force=finite(r.metrics.get("force")),
                       gt_force=finite(r.metrics.get("gt_force")),
                       time=finite(r.duration),
                       time_to_contact=finite(r.metrics.get("time_to_contact")),
                       stiffness=finite(r.metrics.get("stiffness")),
                       gt_peak=max((finite(row.get("gt_force")) or 0.0 for row in r.trace),
                                   default=None))
        rows = ctx.trace
        if rec["status"] == "SUCCEEDED" and t.target > 0.0 and rows:
            rows = [row for row in rows if row["t"] >= rows[-1]["t"] - SETTLED_S + 1e-9]
        elif rows:
            rows = rows[-1:]
        h = ctx.last.frame.homography if ctx.last is not None else None
        rec.update(camera_view(rows, h))
        rec["reported"] = rec["status"] == "SUCCEEDED"
        rec["latency_s"] = finite(getattr(drv, "latency", None))
        rec["frames"] = len(ctx.trace)
        return rec


def camera_view(rows: list[dict[str, Any]], homography: FloatArray | None) -> dict[str, Any]:
    """What the camera's own estimate said over the telemetry ``rows``, beside the truth.

    On the fused sense the skill's force is mostly the fingers' mechanics; these figures are
    the learned estimate's alone (the pressure filter's state): its mean force
    (``visual_force``) and the true mean force over the same frames (``visual_gt_force``), the
    fraction of frames on which it saw contact (``visual_contact``), and the mean distance (m)
    of its centre of pressure to the true one where both exist (``visual_cop_error_m``).
    """
    if not rows:
        return {"visual_force": None, "visual_gt_force": None, "visual_contact": None,
                "visual_cop_error_m": None}
    vis = [finite(r.get("visual_force", r.get("force"))) for r in rows]
    seen = [bool(r.get("visual_contact", r.get("contact"))) for r in rows]
    gt = [finite(r.get("gt_force")) for r in rows]
    cop_err = []
    for r in rows:
        uvxy = [finite(r.get(k)) for k in ("cop_u", "cop_v", "gt_cop_x", "gt_cop_y")]
        if homography is not None and None not in uvxy:
            u, v, x, y = (float(c or 0.0) for c in uvxy)
            xy = apply_homography(np.linalg.inv(homography), [[u, v]])[0]
            cop_err.append(float(np.hypot(xy[0] - x, xy[1] - y)))
    return {
        "visual_force": stats([f for f in vis if f is not None])["mean"],
        "visual_gt_force": stats([f for f in gt if f is not None])["mean"],
        "visual_contact": sum(seen) / len(seen),
        "visual_cop_error_m": stats(cop_err)["mean"],
    }


def summarise(records: list[dict[str, Any]], targets: tuple[float, ...]) -> dict[str, Any]:
    """Per-target true force (mean, spread), absolute error and how many reported the target."""
    per: dict[str, Any] = {}
    for target in targets:
        mine = [r for r in records if r.get("target") == target]
        ok = [r for r in mine if r.get("reported") and r.get("gt_force") is not None]
        gt = [r["gt_force"] for r in ok]
        err = [abs(g - target) for g in gt]
        per[f"{target:g}"] = {
            "target": target,
            "trials": len(mine),
            "reported": len(ok),
            "gt_force": stats(gt),
            "mae": stats(err)["mean"],
            "bias": float(np.mean(gt) - target) if gt else None,
            "no_true_contact": sum(g < NO_CONTACT_N for g in gt),
            "failures": sorted({str(r.get("reason") or r.get("error")) for r in mine
                                if r not in ok}),
        }
    goal = [v for v in per.values() if v["target"] >= 1.0]
    meets = bool(goal) and all(v["mae"] is not None and v["mae"] <= GOAL_MAE
                               and v["reported"] == v["trials"] for v in goal)
    all_err = [abs(r["gt_force"] - r["target"]) for r in records
               if r.get("reported") and r.get("gt_force") is not None and r["target"] >= 1.0]
    return {"per_target": per, "mae_1_to_5": stats(all_err)["mean"], "goal_mae": GOAL_MAE,
            "meets_goal": meets}


def _log(log_dir: str | None, est: str) -> str | None:
    return None if log_dir is None else f"{log_dir}/trials_force_{est}.jsonl"


def run(cfg: ReproduceConfig, estimators: list[str], show_progress: bool = True,
        log_dir: str | None = None) -> dict[str, Any]:
    """All force-control trials for each estimator, with their summary."""
    out: dict[str, Any] = {}
    for est in estimators:
        recs = run_trials(run_trial, trials(cfg, est), cfg.workers, f"force [{est}]",
                          show_progress, _log(log_dir, est))
        out[est] = {"trials": recs, "summary": summarise(recs, cfg.force_targets)}
    return out


def plot(result: dict[str, Any], path: str) -> None:
    """Target against true force with each target's spread, per estimator (Fig. 5)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4.5), dpi=110)
    try:
        marks = {"vpecnet": ("o", "tab:green"), "oracle": ("s", "tab:gray")}
        hi = 1.0
        for k, (est, res) in enumerate(result.items()):
            m, c = marks.get(est, ("^", f"C{k}"))
            off = (k - (len(result) - 1) / 2) * 0.12
            xs, ys = [], []
            for r in res["trials"]:
                if r.get("reported") and r.get("gt_force") is not None:
                    xs.append(r["target"] + off)
                    ys.append(r["gt_force"])
            ax.scatter(xs, ys, marker=m, s=14, alpha=0.45, color=c)
            per = res["summary"]["per_target"]
            tx = [v["target"] + off for v in per.values() if v["gt_force"]["n"]]
            mu = [v["gt_force"]["mean"] for v in per.values() if v["gt_force"]["n"]]
            sd = [v["gt_force"]["std"] for v in per.values() if v["gt_force"]["n"]]
            ax.errorbar(tx, mu, yerr=sd, fmt=m + "-", color=c, capsize=4, label=est)
            hi = max([hi, *[r["target"] for r in res["trials"] if "target" in r]])
        ax.plot([0, hi], [0, hi], "k--", linewidth=1, label="ideal")
        ax.set_xlabel("target force (N)")
        ax.set_ylabel("true force when the skill reports the target (N)")
        ax.set_title("MakeContact: target vs actual (mean ± std, trials)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(path)
    finally:
        plt.close(fig)
