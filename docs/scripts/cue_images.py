"""Draw docs/images/sim_cup_lips.jpg and sim_pneumatic_squash.jpg: each gripper's fingertips
(each cropped around it) seen by rig cameras 0 and 2, in the air and pressed to 1, 3 and 6 N,
so a reader sees how large the visual cues are.

Run: ``MUJOCO_GL=egl python docs/scripts/cue_images.py``.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from vpec_sim.camera import SimCamera
from vpec_sim.driver import SimDriver

OUT = Path(__file__).resolve().parents[1] / "images"
TARGETS_N = (1.0, 3.0, 6.0)
"""``press_until`` targets after the in-air picture."""
HALF_PX = 30
"""Half-side of each crop around a fingertip, before the 2x zoom."""


def _crops(driver: SimDriver, cams: list[SimCamera]) -> list[np.ndarray]:
    tips = driver.world.tip_positions()
    out = []
    for cam in cams:
        image = cam.read().image
        h, w = image.shape[:2]
        for u, v in cam.project(tips):
            x0 = int(np.clip(round(u) - HALF_PX, 0, w - 2 * HALF_PX))
            y0 = int(np.clip(round(v) - HALF_PX, 0, h - 2 * HALF_PX))
            crop = image[y0:y0 + 2 * HALF_PX, x0:x0 + 2 * HALF_PX]
            out.append(cv2.resize(crop, None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST))
    return out


def draw(gripper: str, name: str) -> Path:
    """One gripper's picture: a column per state, a row per camera and fingertip, the true
    force written on top."""
    driver = SimDriver(f"{gripper}_table", seed=0)
    driver.connect()
    cams = [SimCamera(driver, view=v) for v in (0, 2)]
    for cam in cams:
        cam.open()
    try:
        gap = float(driver.world.tip_positions()[:, 2].min())
        driver.move_by("lift", -(gap - 0.005))
        driver.wait_until_idle(5.0)
        driver.advance(0.3)
        columns = []
        for target in (0.0, *TARGETS_N):
            if target:
                driver.press_until(target)
            force = float(driver.ground_truth().force)
            col = np.vstack(_crops(driver, cams))
            cv2.putText(col, f"{force:.1f} N", (6, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6,
                        (255, 255, 255), 2, cv2.LINE_AA)
            columns.append(col)
    finally:
        for cam in cams:
            cam.close()
        driver.close()
    path = OUT / name
    cv2.imwrite(str(path), cv2.cvtColor(np.hstack(columns), cv2.COLOR_RGB2BGR),
                [cv2.IMWRITE_JPEG_QUALITY, 90])
    return path


if __name__ == "__main__":
    print(draw("tendon", "sim_cup_lips.jpg"))
    print(draw("pneumatic", "sim_pneumatic_squash.jpg"))
