"""Run MakeContact, TracePath and GraspSmallObject on the fake rig against the ``imperfect``
estimator, on the fused and the vision-only force sense, and print what each ended with against
the truth (docs/notebook/imperfect-rig-2026-12-23.md records a run).

Usage: ``python docs/scripts/imperfect_rig.py [--seeds 8] [--json out.json]``
"""

from __future__ import annotations

import argparse
import json
import warnings
from collections.abc import Callable
from typing import Any

from vpec_fake import make_imperfect_context

from vpec_skills.skills import GraspSmallObject, MakeContact, SkillResult, TracePath, square

KIN = ((1000.0, 0.0), (0.0, 1000.0))
TARGETS = (1.0, 3.0, 5.0)


def _row(skill: str, sense: str, seed: int, r: SkillResult, world: Any,
         **extra: Any) -> dict[str, Any]:
    gt = [row["gt_force"] for row in r.trace if row.get("gt_force") is not None]
    return {"skill": skill, "sense": sense, "seed": seed, "reason": r.reason.name,
            "true_force": world.force(), "max_true_force": max(gt, default=0.0),
            "reported": r.metrics.get("force"), "stops": world.stops,
            "moving": any(abs(world.targets[j] - v) > 1e-5 for j, v in
                          (("lift", world.lift), ("base", world.odom), ("arm", world.arm))),
            **extra}


def make_contact(sense: str, seed: int) -> list[dict[str, Any]]:
    out = []
    for target in TARGETS:
        w, _d, ctx = make_imperfect_context(sense=sense, object_xy=None,
                                            estimator_options={"seed": seed})
        r = MakeContact(target_force=target, tolerance=0.3).run(ctx)
        out.append(_row("make_contact", sense, seed, r, w, target=target,
                        error=abs(w.force() - target)))
    return out


def trace_path(sense: str, seed: int) -> list[dict[str, Any]]:
    w, _d, ctx = make_imperfect_context(sense=sense, object_xy=None, friction=1.0,
                                        estimator_options={"seed": seed})
    r = TracePath(waypoints=square(0.04), units="m", force=2.0, point="fingertips",
                  jacobian=KIN).run(ctx)
    tracing = [row["gt_force"] for row in r.trace if row.get("phase") == "trace"]
    return [_row("trace_path", sense, seed, r, w, gt_rms_error_m=r.metrics.get("gt_rms_error_m"),
                 min_trace_force=min(tracing, default=None),
                 max_trace_force=max(tracing, default=None))]


def grasp(sense: str, seed: int) -> list[dict[str, Any]]:
    w, _d, ctx = make_imperfect_context(sense=sense, estimator_options={"seed": seed})
    r = GraspSmallObject(force=2.0, radius=3.0, lift_height=0.03, hold_time=2.0).run(ctx)
    return [_row("grasp", sense, seed, r, w, held=w.held, gt_held=r.metrics.get("gt_held"))]


RUNS: dict[str, Callable[[str, int], list[dict[str, Any]]]] = {
    "make_contact": make_contact, "trace_path": trace_path, "grasp": grasp}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--skills", nargs="*", default=list(RUNS))
    ap.add_argument("--senses", nargs="*", default=["fused", "vision"])
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    rows = []
    for skill in args.skills:
        for sense in args.senses:
            for seed in range(args.seeds):
                for row in RUNS[skill](sense, seed):
                    rows.append(row)
                    print(json.dumps(row), flush=True)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
