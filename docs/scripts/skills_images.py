"""Regenerate the pictures of docs/skills.md from real runs in the simulated world (oracle).

Run from the repository root: ``.venv/bin/python docs/scripts/skills_images.py [make_contact]
[trace] [grasp]`` (all by default). Takes a few minutes on a laptop CPU.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from vpec_skills import viz
from vpec_skills.cli.run_cmd import Recorder, default_scene
from vpec_skills.registry import load_camera, load_detector, load_driver, load_estimator
from vpec_skills.skills import GraspSmallObject, MakeContact, SkillContext, TracePath, square
from vpec_skills.types import apply_homography

OUT = Path("docs/images")
TMP = Path("runs/docs")


def _ctx(scene: Any, detector: str | None = None) -> tuple[Any, SkillContext]:
    drv = load_driver("sim", scene=scene, seed=0)
    cam = load_camera("sim", driver=drv, view=0)
    est = load_estimator("oracle", driver=drv, camera=cam)
    det = load_detector("color", preset=detector) if detector else None
    return drv, SkillContext(drv, cam, est, det)


def _record(ctx: SkillContext, name: str) -> Recorder:
    rec = Recorder(TMP / name, fps=30.0, video=False)
    (TMP / name).mkdir(parents=True, exist_ok=True)
    ctx.observers.append(rec.observe)
    return rec


def zoom(img: Any, box: tuple[int, int, int, int] = (150, 90, 350, 250), k: int = 2) -> Any:
    """Crop (u0, v0, u1, v1) of each 480-px panel and enlarge it, panels side by side."""
    import cv2

    u0, v0, u1, v1 = box
    panels = [img[v0:v1, off + u0 : off + u1] for off in range(0, img.shape[1], 480)]
    big = [cv2.resize(p, None, fx=k, fy=k, interpolation=cv2.INTER_NEAREST) for p in panels]
    return viz.hstack(big)


def make_contact() -> dict[str, Any]:
    _drv, ctx = _ctx(default_scene("make-contact", None))
    rec = _record(ctx, "make_contact")
    sk = MakeContact(target_force=3.0)
    r = sk.run(ctx)
    rec.finish(r, sk)
    viz.save_png(OUT / "skills_make_contact.png", zoom(rec.snapshots["last"]))
    force_png = (TMP / "make_contact/force.png").read_bytes()
    (OUT / "skills_make_contact_force.png").write_bytes(force_png)
    return r.to_dict()


def trace() -> dict[str, Any]:
    paths: dict[str, Any] = {}
    out: dict[str, Any] = {}
    for mode in ("open", "closed"):
        _drv, ctx = _ctx(default_scene("trace-path", None))
        f = ctx.camera.read()
        sk = TracePath(waypoints=square(0.08), units="m", force=2.0, speed=0.01,
                       point="fingertips", open_loop=(mode == "open"),
                       open_loop_mode="segments", jacobian="kinematic")
        r = sk.run(ctx)
        out[mode] = r.to_dict()
        assert f.homography is not None and sk.path_px is not None
        Hinv = np.linalg.inv(f.homography)
        paths["reference"] = apply_homography(Hinv, sk.path_px) * 100
        rm = r.metrics.get("gt_rms_error_m") or float("nan")
        paths[f"{mode} loop (RMS {rm * 1000:.1f} mm)"] = sk.truth_m * 100
    viz.path_plot(OUT / "skills_trace_path.png", paths, unit="cm", invert_y=False,
                  title="8 cm square, true fingertip-mean path", linewidth=1.2)
    return out


def grasp() -> dict[str, Any]:
    _drv, ctx = _ctx(default_scene("grasp", "penny"), "penny")
    rec = _record(ctx, "grasp")
    sk = GraspSmallObject(force=3.0, radius=4.0, lift_height=0.05, hold_time=5.0)
    r = sk.run(ctx)
    rec.finish(r, sk)
    crops = []
    for k in ("servo", "close", "hold"):
        img = rec.snapshots.get(k)
        if img is not None:
            crops.append(viz.put_text(zoom(img[:, :480], (130, 60, 350, 280), 1), k, (6, 210)))
    if crops:
        viz.save_png(OUT / "skills_grasp_penny.png", viz.hstack(crops))
    return r.to_dict()


def main() -> None:
    which = sys.argv[1:] or ["make_contact", "trace", "grasp"]
    OUT.mkdir(parents=True, exist_ok=True)
    res = {w: {"make_contact": make_contact, "trace": trace, "grasp": grasp}[w]() for w in which}
    print(json.dumps(res, indent=1, default=str))


if __name__ == "__main__":
    main()
