"""The learned loop, reduced: force control, the square with IBVS and the penny grasp on the
bundled model, every trial in one pool, and the figures that judge them.

This is CI's check of the project's claim, closed-loop control on a learned estimate
(``tests/test_loop_check.py``). Each seed gives force control at first contact and at 1-5 N
on the sensor, one square traced with IBVS and one penny grasp on the table, as
``vpec reproduce`` runs them (:mod:`~vpec_skills.experiments.force`,
:mod:`~vpec_skills.experiments.trajectory`, :mod:`~vpec_skills.experiments.grasping`). The
figures judge the loop by the world's truth, and the learned estimate by itself: on the fused
sense the force a skill regulates is mostly the fingers' mechanics, so the camera's own force,
its contact and its centre of pressure at the settled press are reported apart.

``python -m vpec_skills.experiments.loop_check --seed 4501 --seed 4502`` prints the figures
as JSON (``--model tendon=M.pt`` checks another checkpoint).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from typing import Any

from vpec_skills.experiments import force, grasping, trajectory
from vpec_skills.experiments.common import ReproduceConfig, run_trials, stats

Spec = force.ForceTrial | trajectory.TraceTrial | grasping.GraspTrial

TARGETS = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)
"""Force targets (N); 0 is first contact."""
SQUARE_SIDE = 0.03
SQUARE_SPEED = 0.02
"""The reduced square (m, m/s), as ``vpec reproduce --quick``."""


def config(seed: int, models: tuple[tuple[str, str], ...] = ()) -> ReproduceConfig:
    """One seed's run: the full protocol's budgets, the reduced square, one trial each."""
    return ReproduceConfig.preset(
        False, seed=seed, with_oracle=False, models=models, force_targets=TARGETS,
        force_trials=1, traj_side=SQUARE_SIDE, traj_speed=SQUARE_SPEED, traj_trials=1,
        grasp_objects=("penny",), grasp_trials=1)


def specs(seeds: Sequence[int], models: tuple[tuple[str, str], ...] = ()) -> list[Spec]:
    """Every trial of the check, the long ones first so two workers finish together."""
    out: list[Spec] = []
    for seed in seeds:
        cfg = config(seed, models)
        out += grasping.trials(cfg, "vpecnet")
        out += [t for t in trajectory.trials(cfg, "vpecnet") if t.mode == "ibvs"]
    for seed in seeds:
        out += force.trials(config(seed, models), "vpecnet")
    return out


def run_trial(spec: Spec) -> dict[str, Any]:
    """Run one trial of any of the three kinds; its record names the kind."""
    if isinstance(spec, force.ForceTrial):
        rec, kind = force.run_trial(spec), "force"
    elif isinstance(spec, trajectory.TraceTrial):
        rec, kind = trajectory.run_trial(spec), "trace"
    else:
        rec, kind = grasping.run_trial(spec), "grasp"
    for k in ("ref_m", "skill_ref_m", "gt_m"):
        rec.pop(k, None)
    return {"kind": kind, **rec}


def run(seeds: Sequence[int], models: tuple[tuple[str, str], ...] = (), workers: int = 2
        ) -> list[dict[str, Any]]:
    """Every trial's record, in :func:`specs` order (a trial that raised holds ``error``)."""
    return run_trials(run_trial, specs(seeds, models), workers, show_progress=False)


def _mean(values: Sequence[float | None]) -> float | None:
    return stats([v for v in values if v is not None])["mean"]


def figures(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """What the check judges, from the trial records (N, m; see the module doc).

    Force: ``reported`` of ``pressed`` trials at 1-5 N, their MAE and worst error of the true
    force, the worst overshoot (true peak over target), the true force at first contact.
    The camera's own estimate over the settled presses: ``visual_ratio`` (its summed force
    over the summed true force), ``visual_contact`` (the least fraction of frames seen in
    contact), ``visual_cop_error_m`` (the worst mean centre-of-pressure error, over the
    ``cop_measured`` presses where the camera gave one), and at first
    contact whether it saw the touch. The square: true RMS error and completion per run. The
    penny: held per trial, with its ending.
    """
    errors = [r for r in records if "error" in r]
    press = [r for r in records if r.get("kind") == "force" and r.get("target", 0.0) > 0.0]
    first = [r for r in records if r.get("kind") == "force" and r.get("target") == 0.0]
    trace = [r for r in records if r.get("kind") == "trace"]
    grasp = [r for r in records if r.get("kind") == "grasp"]
    rep = [r for r in press if r.get("reported") and r.get("gt_force") is not None]
    err = [abs(r["gt_force"] - r["target"]) for r in rep]
    settled = [r for r in rep if r.get("visual_force") is not None
               and r.get("visual_gt_force")]
    vis_sum = sum(r["visual_force"] for r in settled)
    gt_sum = sum(r["visual_gt_force"] for r in settled)
    return {
        "errors": [r["error"] for r in errors],
        "force": {
            "pressed": len(press),
            "reported": len(rep),
            "endings": [(r.get("target"), r.get("reason")) for r in press],
            "true": [(r["target"], round(r["gt_force"], 3)) for r in rep],
            "mae": _mean(err),
            "max_error": max(err, default=None),
            "max_overshoot": max((r["gt_peak"] - r["target"] for r in press
                                  if r.get("gt_peak") is not None), default=None),
            "first_contact": [r.get("gt_force") for r in first],
            "first_contact_reported": sum(bool(r.get("reported")) for r in first),
        },
        "camera": {
            "settled": len(settled),
            "visual_ratio": vis_sum / gt_sum if gt_sum > 0 else None,
            "per_trial": [(r["target"], round(r["visual_force"], 3),
                           round(r["visual_gt_force"], 3)) for r in settled],
            "visual_contact": min((r["visual_contact"] for r in rep
                                   if r.get("visual_contact") is not None), default=None),
            "cop_measured": sum(r.get("visual_cop_error_m") is not None for r in rep),
            "visual_cop_error_m": max((r["visual_cop_error_m"] for r in rep
                                       if r.get("visual_cop_error_m") is not None),
                                      default=None),
            "first_contact_seen": [r.get("visual_contact") for r in first],
        },
        "trace": [{"reason": r.get("reason"), "rms_m": r.get("rms_m"), "max_m": r.get("max_m"),
                   "completed": r.get("completed"), "true_force": r.get("gt_trace_force")}
                  for r in trace],
        "grasp": [{"success": r.get("success"), "reason": r.get("reason"),
                   "phase_reached": r.get("phase_reached"),
                   "detection_error_px": r.get("detection_error_px")} for r in grasp],
    }


def _model(text: str) -> tuple[str, str]:
    gripper, sep, path = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"--model takes GRIPPER=PATH, got {text!r}")
    return gripper, path


def main(argv: Sequence[str] | None = None) -> None:
    """Run the check and print its figures (and, with ``--records``, every record) as JSON."""
    ap = argparse.ArgumentParser(prog="python -m vpec_skills.experiments.loop_check",
                                 description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--seed", type=int, action="append", required=True)
    ap.add_argument("--model", type=_model, action="append", default=[])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--records", action="store_true")
    a = ap.parse_args(argv)
    recs = run(a.seed, tuple(a.model), a.workers)
    out: dict[str, Any] = {"seeds": a.seed, "figures": figures(recs)}
    if a.records:
        out["records"] = recs
    print(json.dumps(out, indent=1, default=str))


if __name__ == "__main__":
    main()
