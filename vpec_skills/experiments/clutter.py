"""Beyond Table II: a cluttered table. Pick the named object, leave the others where they lie.

Each scene puts three to five of the eleven Table II objects on the plain table: the named one
(drawn first) in the grasping experiment's region in front of the gripper, the others around it,
some touching it or each other (edge to edge, each turned to face its neighbour with its
width). Neighbours stay out of the band the open fingertips press, slide and close in (from
the gripper's start to the named object, the open aperture wide): the grasp has one closing
direction and one approach, so an object in that band is a different task (pushing it aside
first). The gripper first reads its
empty close (the held check's reference), then ``GraspSmallObject(label=named)`` with the named
kind's ``color`` preset runs. Success = the skill holds it 5 s, the world agrees it is held and
no other object moved more than :data:`MAX_DISTURBANCE` on the table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from vpec_skills.experiments.common import TABLE_II, ReproduceConfig, finite, run_trials, trial_seed
from vpec_skills.experiments.grasping import (
    PLACE_X,
    PLACE_Y,
    SCENE,
    START,
    aperture_for,
    grasp_table,
)
from vpec_skills.skills import GraspSmallObject, SkillContext

MAX_DISTURBANCE = 0.01
"""How far (m) another object may move on the table for a pick to count."""
GOAL_SUCCESSES = 18
"""Of :data:`SCENES` scenes (issue 40)."""
SCENES = 20
KEEP_OUT_Y = 0.014
"""Neighbours keep this far (m) beyond the fingertips' path (start to target) across it."""
GAP = 0.0005
"""Edge-to-edge gap (m) of two objects placed touching."""


def _dims(kind: str) -> tuple[float, float]:
    """(length, width) of a kind's footprint (m)."""
    L, W = (float(v) / 1000.0 for v in TABLE_II[kind][0].split(" x ")[:2])
    return L, W


@dataclass(frozen=True)
class ClutterScene:
    """One cluttered table: the named kind first, each object (kind, x, y, yaw)."""

    index: int
    seed: int
    objects: tuple[tuple[str, float, float, float], ...]
    rate: float
    view: int
    width: int
    height: int
    estimator: str
    timeout: float = 75.0
    detector: str = "color"
    latency: float | None = None
    sense: str = "fused"

    @property
    def target(self) -> str:
        """The kind to pick."""
        return self.objects[0][0]


@dataclass(frozen=True)
class _Placed:
    x: float
    y: float
    yaw: float
    length: float
    width: float

    def extent(self, ang: float) -> float:
        """Half-extent (m) of the footprint along direction ``ang`` (its support function)."""
        a = ang - self.yaw
        return self.length / 2 * abs(math.cos(a)) + self.width / 2 * abs(math.sin(a))


def _free(x: float, y: float, radius: float, placed: list[_Placed], skip: _Placed | None,
          target: _Placed, reach: float) -> bool:
    """Whether a neighbour within ``radius`` of (x, y) stays out of the band the fingertips
    press, slide and close in (from the start to the target, the open aperture wide) and clear
    of every placed object but ``skip`` (bounding circles)."""
    x0, x1 = min(START[0], target.x) - reach, max(START[0], target.x) + reach
    y0, y1 = min(START[1], target.y) - KEEP_OUT_Y, max(START[1], target.y) + KEEP_OUT_Y
    if x0 - radius < x < x1 + radius and y0 - radius < y < y1 + radius:
        return False
    return all(math.hypot(x - p.x, y - p.y) >= radius + p.length / 2 + GAP
               for p in placed if p is not skip)


def scene(seed: int) -> tuple[tuple[str, float, float, float], ...]:
    """Draw one scene's objects (see the module doc): (kind, x, y, yaw), the named first."""
    rng = np.random.default_rng(seed)
    kinds = list(TABLE_II)
    n = int(rng.integers(3, 6))
    chosen = [kinds[int(i)] for i in rng.choice(len(kinds), size=n, replace=False)]
    L0, W0 = _dims(chosen[0])
    target = _Placed(START[0] + float(rng.uniform(*PLACE_X)),
                     START[1] + float(rng.uniform(*PLACE_Y)),
                     float(rng.uniform(0, 2 * math.pi)), L0, W0)
    reach = aperture_for(chosen[0]) / 2 + 0.012
    placed = [target]
    out = [(chosen[0], target.x, target.y, target.yaw)]
    for kind in chosen[1:]:
        L, W = _dims(kind)
        for _ in range(300):
            anchor = placed[int(rng.integers(len(placed)))]
            ang = float(rng.uniform(0, 2 * math.pi))
            if rng.random() < 0.6:  # touching: the width faces the anchor, edge to edge
                d = anchor.extent(ang) + W / 2 + GAP
                yaw, skip = ang + math.pi / 2, anchor
            else:
                d = anchor.length / 2 + L / 2 + float(rng.uniform(0.005, 0.02))
                yaw, skip = float(rng.uniform(0, 2 * math.pi)), None
            x, y = anchor.x + d * math.cos(ang), anchor.y + d * math.sin(ang)
            if _free(x, y, L / 2, placed, skip, target, reach):
                placed.append(_Placed(x, y, yaw, L, W))
                out.append((kind, x, y, yaw))
                break
    return tuple(out)


def scenes(cfg: ReproduceConfig, estimator: str) -> list[ClutterScene]:
    """``cfg.extra['clutter_scenes']`` (default :data:`SCENES`) scenes, seeded from the run."""
    n = int(cfg.extra.get("clutter_scenes", SCENES))
    rate = cfg.rate_for("grasping")
    out = []
    for k in range(n):
        s = trial_seed(cfg.seed, 11, k)
        out.append(ClutterScene(k, s, scene(s), rate, cfg.view, cfg.width, cfg.height,
                                estimator, cfg.grasp_timeout, cfg.detector, cfg.latency,
                                cfg.sense))
    return out


def run_scene(t: ClutterScene) -> dict[str, Any]:
    """Lay the table, pick the named object, judge with the world's ground truth."""
    kind = t.target
    ap = aperture_for(kind)
    objects = [{"kind": k, "x": x, "y": y, "yaw": yaw} for k, x, y, yaw in t.objects]
    with grasp_table(kind, objects, SCENE, t.seed, t.rate, t.view, t.width, t.height,
                     t.latency, t.estimator, t.detector) as (drv, cam, est, det, empty):
        truth0 = getattr(drv, "ground_truth")().objects  # noqa: B009 - the sim's driver
        ctx = SkillContext(drv, cam, est, detector=det, sense=t.sense)
        skill = GraspSmallObject(det, label=kind, hold_time=5.0, timeout=t.timeout,
                                 open_aperture=ap, empty_close=empty)
        r = skill.run(ctx)
        truth = ctx.last.truth if ctx.last is not None else None
        held = bool(truth.held.get(kind)) if truth is not None else None
        moved: dict[str, float] = {}
        if truth is not None:
            for name, pose in truth.objects.items():
                if name != kind and name in truth0:
                    x0, y0 = truth0[name][:2]
                    moved[name] = float(math.hypot(pose[0] - x0, pose[1] - y0))
        worst = max(moved.values(), default=0.0)
        disturbed = worst > MAX_DISTURBANCE
        success = r.succeeded and bool(held) and not disturbed
        if success:
            reason = "OK"
        elif r.succeeded and not held:
            reason = "NOT_HELD_GT"
        elif r.succeeded:
            reason = "DISTURBED"
        else:
            reason = str(r.reason)
        return {
            "estimator": t.estimator, "index": t.index, "seed": t.seed, "target": kind,
            "objects": [list(o) for o in t.objects], "success": success, "reason": reason,
            "skill_status": str(r.status), "message": r.message.splitlines()[0] if r.message
            else "", "gt_held": held, "moved_m": moved, "max_moved_m": finite(worst),
            "attempts": r.metrics.get("attempts"),
            "held_evidence": r.metrics.get("held_evidence"),
            "blind_steps": r.metrics.get("blind_steps", 0),
            "duration": finite(r.duration), "detector": t.detector,
        }


def summarise(records: list[dict[str, Any]], scenes_run: int) -> dict[str, Any]:
    """Named objects held with the others left, failure reasons, the goal check."""
    ok = sum(bool(r.get("success")) for r in records)
    reasons: dict[str, int] = {}
    for r in records:
        if not r.get("success"):
            key = str(r.get("reason") or r.get("error") or "ERROR")
            reasons[key] = reasons.get(key, 0) + 1
    full = scenes_run >= SCENES
    return {"successes": ok, "scenes": len(records), "failures": reasons,
            "detectors": sorted({str(r.get("detector")) for r in records if r.get("detector")}),
            "goal": GOAL_SUCCESSES if full else None,
            "meets_goal": (ok >= GOAL_SUCCESSES) if full else None}


def run(cfg: ReproduceConfig, estimators: list[str], show_progress: bool = True,
        log_dir: str | None = None) -> dict[str, Any]:
    """Every clutter scene for each estimator, with its summary."""
    out: dict[str, Any] = {}
    for est in estimators:
        todo = scenes(cfg, est)
        log = None if log_dir is None else f"{log_dir}/trials_clutter_{est}.jsonl"
        recs = run_trials(run_scene, todo, cfg.workers, f"clutter [{est}]", show_progress, log)
        out[est] = {"trials": recs, "summary": summarise(recs, len(todo))}
    return out
