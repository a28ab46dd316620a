"""Estimation (the paper's Table I): VPEC-Net's metrics per gripper on held-out simulated frames.

Held-out sequences are recorded fresh, from a seed stream separate from the training
campaign's: a random start over the sensor, one random rig camera and lighting, and scripted
presses at random depths, slides, gripper closes and lifts (the campaign's kinds of action).
Truth = the oracle's ground-truth pressure warped into the frame; the learned model's frame-aligned
estimate is compared with it inside VPEC's evaluation region (the sensor's box in the image grown
1.1 x), with the dataset-level sums of :class:`~vpec_skills.metrics.PressureMetrics`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vpec_skills.experiments.common import (
    ReproduceConfig,
    estimator_available,
    learned_estimator,
    run_trials,
    sim_world,
    trial_seed,
)
from vpec_skills.metrics import PressureMetrics
from vpec_skills.registry import load_estimator
from vpec_skills.types import GRIPPERS, FloatArray, apply_homography

SENSOR_W, SENSOR_H = 185 * 0.00125, 105 * 0.00125
PAPER_TABLE_I: dict[str, dict[str, float]] = {
    "tendon": {"temporal_accuracy": 0.959, "contact_iou": 0.738, "volumetric_iou": 0.582,
               "mae_pa": 5.3},
    "pneumatic": {"temporal_accuracy": 0.951, "contact_iou": 0.633, "volumetric_iou": 0.520,
                  "mae_pa": 9.7},
}
"""The paper's Table I (held-out real data)."""
STRIDE = 3
LIGHTINGS = ("both", "left", "right")


@dataclass(frozen=True)
class EstimationSequence:
    """One held-out sequence."""

    gripper: str
    index: int
    seed: int
    frames: int
    scene: str | None
    variant: str
    width: int
    height: int
    example_png: str | None = None
    models: tuple[tuple[str, str], ...] = ()


def sequences(cfg: ReproduceConfig, out_dir: str | None) -> list[EstimationSequence]:
    """``est_sequences`` per gripper; the first of each also saves an example image."""
    out = []
    for gi, g in enumerate(GRIPPERS):
        for i in range(cfg.est_sequences):
            png = (str(Path(out_dir) / f"results_estimation_{g}.png")
                   if out_dir is not None and i == 0 else None)
            out.append(EstimationSequence(g, i, trial_seed(cfg.seed, 4, gi, i), cfg.est_frames,
                                          cfg.scene, cfg.variant, cfg.width, cfg.height, png,
                                          cfg.models))
    return out


def eval_box(homography: FloatArray, width: int, height: int) -> tuple[int, int, int, int]:
    """VPEC's evaluation region in frame pixels: the sensor's image box grown 1.1 x, clipped."""
    corners = np.array([[0, 0], [SENSOR_W, 0], [SENSOR_W, SENSOR_H], [0, SENSOR_H]])
    px = apply_homography(homography, corners)
    lo, hi = px.min(axis=0), px.max(axis=0)
    mid, half = (lo + hi) / 2, (hi - lo) / 2 * 1.1
    u0, v0 = np.floor(mid - half).astype(int)
    u1, v1 = np.ceil(mid + half).astype(int)
    return max(0, u0), max(0, v0), min(width, u1 + 1), min(height, v1 + 1)


def _moves(rng: np.random.Generator, contact_lift: float, q0: dict[str, float]
           ) -> list[tuple[dict[str, float], float, int]]:
    """One episode: (joint targets, lift speed, hold ticks) steps."""
    above = contact_lift + float(rng.uniform(0.003, 0.012))
    base = q0["base"] + float(rng.uniform(-0.025, 0.025))
    arm = q0["arm"] + float(rng.uniform(-0.012, 0.012))
    steps: list[tuple[dict[str, float], float, int]] = [(
        {"lift": above, "base": base, "arm": arm, "wrist_yaw": float(rng.uniform(-0.6, 0.6)),
         "gripper": float(rng.uniform(0.03, 0.07))}, 0.1, 0)]
    action = rng.choice(["press", "slide", "close", "hover"])
    vz = float(rng.uniform(0.01, 0.06))
    if action == "hover":
        steps.append(({"lift": contact_lift + float(rng.uniform(0.001, 0.01))}, vz, 4))
        return steps
    depth = float(rng.uniform(0.0008, 0.013))
    steps.append(({"lift": contact_lift - depth}, vz, int(rng.integers(3, 12))))
    if action == "slide":
        steps.append(({"base": base + float(rng.uniform(-0.02, 0.02)),
                       "arm": arm + float(rng.uniform(-0.012, 0.012))}, vz, 2))
    elif action == "close":
        steps.append(({"gripper": float(rng.uniform(0.0, 0.02))}, vz, 6))
    steps.append(({"lift": above}, 0.06, 0))
    return steps


def run_sequence(s: EstimationSequence) -> dict[str, Any]:
    """Record one held-out sequence and accumulate the learned model's metrics on it."""
    rng = np.random.default_rng(s.seed)
    x = float(rng.uniform(0.08, 0.15))
    y = float(rng.uniform(0.05, 0.08))
    h = float(rng.uniform(0.004, 0.015))
    robot = {"x": x, "y": y, "height": h, "wrist_yaw": float(rng.uniform(-0.6, 0.6)),
             "gripper": 0.05}
    view = int(rng.integers(0, 4))
    lighting = str(rng.choice(LIGHTINGS))
    scene = s.scene or f"{s.gripper}_sensor"
    overrides: dict[str, Any] = {"robot": robot, "lighting": lighting}
    if s.scene is not None:
        overrides["gripper"] = s.gripper
    net = learned_estimator(s.gripper, s.variant, s.models)
    metrics = PressureMetrics()
    forces: list[float] = []
    best: tuple[float, Any, Any, Any] | None = None
    with sim_world(scene, s.seed, 30.0, view, s.width, s.height,
                   camera_options={"lighting": lighting}, **overrides) as (drv, cam):
        oracle = load_estimator("oracle", driver=drv, camera=cam)
        q0 = drv.state().positions
        contact_lift = q0["lift"] - h
        set_speed = getattr(drv, "set_speed", None)
        plan: list[tuple[dict[str, float], float, int]] = []
        hold = 0
        while metrics.frames < s.frames:
            st = drv.state()
            if not st.moving:
                if hold > 0:
                    hold -= 1
                else:
                    if not plan:
                        plan = _moves(rng, contact_lift, q0)
                    targets, vz, hold = plan.pop(0)
                    if set_speed is not None:
                        set_speed("lift", vz)
                    for j, v in targets.items():
                        drv.move_to(j, v)  # type: ignore[arg-type]
            drv_step = getattr(drv, "step", None)
            if drv_step is not None:
                drv_step(STRIDE - 1)
            frame = cam.read()
            truth = oracle.estimate(frame)
            pred = net.estimate(frame)
            assert frame.homography is not None
            u0, v0, u1, v1 = eval_box(frame.homography, *frame.size)
            metrics.update(pred.pressure[v0:v1, u0:u1], truth.pressure[v0:v1, u0:u1])
            forces.append(truth.force)
            if s.example_png and (best is None or truth.force > best[0]):
                best = (truth.force, frame.image.copy(), truth.pressure.copy(),
                        pred.pressure.copy())
    if s.example_png and best is not None:
        _example(s.example_png, s.gripper, *best)
    return {"gripper": s.gripper, "index": s.index, "seed": s.seed, "view": view,
            "lighting": lighting, "sums": dataclasses.asdict(metrics),
            "contact_frames": int(sum(f > 0.05 for f in forces)),
            "max_force": float(max(forces, default=0.0))}


def _example(path: str, gripper: str, force: float, image: Any, truth: Any, pred: Any) -> None:
    from vpec_skills import viz

    vmax = float(max(np.max(truth), 1.0))
    a = viz.put_text(image, f"{gripper}: camera frame")
    b = viz.put_text(viz.overlay(image, truth, vmax_pa=vmax), f"truth {force:.2f} N")
    c = viz.put_text(viz.overlay(image, pred, vmax_pa=vmax), "VPEC-Net")
    viz.save_png(path, viz.hstack([a, b, c]))


def run(cfg: ReproduceConfig, out_dir: str | None, show_progress: bool = True
        ) -> dict[str, Any]:
    """Table I per gripper for the learned model (the oracle is the truth itself: 100 %)."""
    out: dict[str, Any] = {"paper": PAPER_TABLE_I, "grippers": {}}
    todo = []
    for s in sequences(cfg, out_dir):
        why = estimator_available("vpecnet", s.gripper, cfg.variant, cfg.models)
        if why is not None:
            out["grippers"].setdefault(s.gripper, {"available": False, "reason": why})
            continue
        todo.append(s)
    recs = run_trials(run_sequence, todo, cfg.workers, "estimation [vpecnet]", show_progress)
    for g in GRIPPERS:
        mine = [r for r in recs if r.get("gripper") == g]
        if not mine:
            continue
        total = PressureMetrics()
        for r in mine:
            if "sums" in r:
                total.merge(PressureMetrics(**r["sums"]))
        entry: dict[str, Any] = {"available": True, "sequences": mine}
        errors = [r["error"] for r in mine if "error" in r]
        if errors:
            entry["errors"] = errors
        if total.frames:
            entry["metrics"] = total.result()
            entry["example"] = (Path(out_dir) / f"results_estimation_{g}.png").name \
                if out_dir is not None else None
        out["grippers"][g] = entry
    return out
