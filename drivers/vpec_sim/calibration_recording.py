"""Force-calibration recordings in the sim: the gripper moves the way the skills move.

Each episode is one VPEC sequence in a fresh world (its own seed): the gripper starts 3-5 cm
above a random spot of the sensor, comes down at MakeContact's approach speed, presses in
steps to a random force in 0-6 N, holds, then slides along the surface, closes its fingers
or steps the force again, and lifts off. The camera and the simulated Sensel are read on
every control tick at the skills' rate, so ``vpec calibrate force`` pairs each frame's
estimated force with the sensor's, exactly as it does with a real recording.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vpec_skills.data import CameraCalibration, SequenceWriter
from vpec_skills.errors import InvalidInputError
from vpec_skills.types import check_gripper

SPOT = ((0.085, 0.145), (0.05, 0.08))
"""Where an episode starts over the sensor (surface x, y ranges in m): both tips on it."""
ACTIONS = ("hold", "slide", "close", "steps")


@dataclass(frozen=True)
class EpisodeSpec:
    """One calibration episode."""

    gripper: str
    seed: int
    rate: float = 12.0
    view: int = 0
    width: int = 480
    height: int = 384
    table_look: bool = False


@dataclass
class _Goal:
    """What the script wants now: a force to press to (N) or joint targets to reach."""

    force: float | None = None
    targets: dict[str, float] | None = None
    speed: float = 0.01
    hold: float = 0.0


def _script(rng: np.random.Generator, start: dict[str, float], gripper: str,
            presses: int = 3) -> Iterator[_Goal]:
    """The episode's goals, in order: ``presses`` times a press, an action and a lift-off."""
    for _ in range(presses):
        yield _Goal(force=float(rng.uniform(0.3, 6.0)) if rng.random() < 0.9 else 0.2,
                    speed=0.01, hold=float(rng.uniform(0.5, 1.5)))
        action = str(rng.choice(ACTIONS))
        if action == "slide":
            d = rng.uniform(-0.02, 0.02, 2)
            yield _Goal(targets={"base": start["base"] + float(d[0]),
                                 "arm": start["arm"] + float(d[1])},
                        speed=float(rng.uniform(0.005, 0.02)), hold=0.5)
        elif action == "close":
            closed = float(rng.uniform(0.0, 0.02)) if gripper == "tendon" else float(
                rng.uniform(-0.01, 0.015))
            yield _Goal(targets={"gripper": closed}, hold=1.0)
            yield _Goal(targets={"gripper": float(rng.uniform(0.03, 0.05))}, hold=0.3)
        elif action == "steps":
            for _ in range(int(rng.integers(1, 4))):
                yield _Goal(force=float(rng.uniform(0.3, 6.0)), speed=0.004,
                            hold=float(rng.uniform(0.4, 1.0)))
        yield _Goal(targets={"lift": start["lift"] - float(rng.uniform(0.005, 0.03))},
                    speed=0.03, hold=0.3)


def record_episode(spec: EpisodeSpec, path: str | os.PathLike[str]) -> dict[str, Any]:
    """Run one episode in a fresh world and write it as a VPEC sequence at ``path``."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from vpec_sim.camera import SimCamera
    from vpec_sim.driver import SimDriver
    from vpec_sim.sensor import SimSensor

    check_gripper(spec.gripper)
    rng = np.random.default_rng([spec.seed, 17])
    robot = {"x": float(rng.uniform(*SPOT[0])), "y": float(rng.uniform(*SPOT[1])),
             "height": float(rng.uniform(0.03, 0.05)),
             "gripper": float(rng.uniform(0.03, 0.05))}
    look: dict[str, Any] = {"sensor_look": "table"} if spec.table_look else {}
    driver = SimDriver(f"{spec.gripper}_sensor", seed=spec.seed, control_rate=spec.rate,
                       latency=0.0, robot=robot, **look)
    driver.connect()
    cam = SimCamera(driver, view=spec.view, width=spec.width, height=spec.height)
    sensor = SimSensor(driver)
    out = Path(path)
    if out.exists():
        shutil.rmtree(out)
    start = driver.state().positions
    cal = CameraCalibration.from_pose(cam.K, cam.R, cam.t, spec.width, spec.height)
    extra = {"simulated": True, "calibration_recording": True, "seed": spec.seed,
             "rate_hz": spec.rate, "camera": cam.name, "table_look": spec.table_look}
    forces: list[float] = []
    dt = 1.0 / spec.rate
    try:
        with SequenceWriter(out, [cal], spec.gripper, extra=extra) as w:
            for goal in _script(rng, start, spec.gripper):
                _pursue(driver, goal, dt, lambda: _record(w, cam, sensor, driver, forces))
    finally:
        cam.close()
        sensor.close()
        driver.close()
    f = np.asarray(forces)
    return {"path": str(out), "frames": len(f), "max_force_n": float(f.max(initial=0.0)),
            "contact_fraction": float((f > 0.05).mean()) if len(f) else 0.0}


def _record(w: SequenceWriter, cam: Any, sensor: Any, driver: Any, forces: list[float]) -> None:
    frame = cam.read()
    sf = sensor.read()
    forces.append(sf.force)
    w.add([frame.image], sf.pressure / 1000.0, frame.timestamp,
          info={"force_n": sf.force, "gt_force_n": driver.ground_truth().force})


def _pursue(driver: Any, goal: _Goal, dt: float, tick: Any, limit: float = 12.0) -> None:
    """Drive toward ``goal`` one control tick at a time (each tick records a frame), then hold.

    A force goal lowers the lift at ``goal.speed`` until the true force reaches it, then
    steps the lift by the true force's error, as a force loop would; joint goals move there.
    """
    t = 0.0
    held = 0.0
    if goal.targets is not None:
        for j, v in goal.targets.items():
            driver.set_speed(j, max(goal.speed, 1e-3))
            driver.move_to(j, v)
    while t < limit and held < goal.hold:
        tick()
        t += dt
        if goal.force is None:
            held = held + dt if not driver.state().moving else 0.0
            continue
        f = driver.ground_truth().force
        err = goal.force - f
        lift = driver.state().positions["lift"]
        if f < 0.05:
            driver.move_to("lift", lift - goal.speed * dt)
        elif abs(err) > 0.15:
            driver.move_to("lift", lift - float(np.clip(err / 1500.0, -4e-4, 4e-4)))
        else:
            held += dt


def record_calibration(
    out: str | os.PathLike[str],
    gripper: str,
    episodes: int = 40,
    seed: int = 500000,
    rate: float = 12.0,
    view: int = 0,
    width: int = 480,
    height: int = 384,
    show_progress: bool = True,
) -> list[dict[str, Any]]:
    """Record ``episodes`` calibration episodes under ``out`` (one sequence each).

    Seeds ``seed``, ``seed + 1``, ... name the worlds; keep them apart from the seeds models
    are trained, tuned and evaluated on. Every other episode draws the sensor with the
    robot experiments' table look.
    """
    from vpec_skills.utils import progress

    if episodes < 1:
        raise InvalidInputError(f"episodes must be at least 1, got {episodes}")
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    rows = []
    for i in progress(range(episodes), desc=f"calibration [{gripper}]",
                      disable=None if show_progress else True):
        spec = EpisodeSpec(gripper, seed + i, rate, view, width, height, table_look=i % 2 == 1)
        rows.append(record_episode(spec, root / f"episode_{i:03d}"))
    return rows
