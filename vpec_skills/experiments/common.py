"""What the reproduced experiments share: the run configuration, opening a simulated world and
an estimator through the registry, seeding, and running independent trials (in parallel worker
processes when asked).

Every trial is a plain, picklable spec in and a JSON-ready dict out, so trials can run in any
process and the report is built from the dicts alone.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass, field
from multiprocessing import get_context
from typing import Any, TypeVar

import numpy as np

from vpec_skills.errors import InvalidInputError
from vpec_skills.interfaces import Camera, PressureEstimator, RobotDriver
from vpec_skills.registry import load_camera, load_driver, load_estimator
from vpec_skills.utils import progress

ESTIMATORS = ("vpecnet", "oracle")
EXPERIMENTS = ("estimation", "force", "trajectory", "grasping")
"""The paper's experiments: what ``vpec reproduce`` runs by default."""
BEYOND = ("clutter",)
"""Experiments past the paper, run when ``--only`` names them."""

TABLE_II: dict[str, tuple[str, int]] = {
    "washer": ("10 x 10 x 1", 9),
    "small_green_pill": ("10 x 6 x 6", 10),
    "large_pill": ("21 x 8 x 8", 9),
    "microsd_card": ("15 x 11 x 1", 8),
    "cable_segment": ("82 x 4 x 4", 10),
    "penny": ("19 x 19 x 1.5", 9),
    "bottle_cap": ("30 x 30 x 13", 9),
    "aa_battery": ("50 x 14 x 14", 9),
    "binder_clip": ("25 x 24 x 19", 9),
    "screw": ("32 x 9 x 9", 10),
    "tape_roll": ("36 x 36 x 13", 10),
}
"""The paper's Table II: object -> (L x W x H in mm, grasp successes out of 10)."""

QUICK_OBJECTS = ("penny", "screw", "bottle_cap")
DEFAULT_RATES = {"estimation": 30.0, "force": 12.0, "trajectory": 12.0, "grasping": 12.0}
"""Camera/control rate per experiment (Hz) unless ``--rate`` sets one for all."""


@dataclass(frozen=True)
class ReproduceConfig:
    """One ``vpec reproduce`` run.

    Attributes:
        quick: the reduced CI version (fewer trials, shorter paths, no oracle beside the
            learned model).
        seed: seeds every trial (each trial derives its own seed from it and its index).
        scene: a scene (preset name or YAML file) replacing each robot experiment's default
            world; the experiments override only what their protocol fixes (start pose,
            objects, the sensor for grasping).
        estimator: the estimator evaluated: "vpecnet" (learned) or "oracle".
        variant: vpecnet model variant ("light" bundled, or "full").
        models: (gripper, checkpoint path) pairs replacing the bundled vpecnet models.
        with_oracle: also run the oracle beside the learned model, as the upper bound.
        rate: camera / control rate (Hz) for every experiment, or None for each one's default:
            12 Hz (the paper's VPEC-Net rate) for the three robot experiments.
        latency: the sim's frame-to-command latency (s) in the robot experiments, or None
            for the honest clock's default, the bundled estimator's on 2 CPU cores
            (:mod:`vpec_sim.clock`); 0 runs the world lock-step.
        sense: the force sense the skills run on ("fused", "mechanics" or "vision";
            :mod:`vpec_skills.fusion`).
        width, height: camera image size (px).
        view: which rig camera the robot experiments use.
        workers: parallel worker processes for the trials (1 = in this process).
        experiments: which experiments to run.
        est_sequences: held-out sequences per gripper (estimation).
        est_frames: frames per held-out sequence.
        force_targets: target forces (N).
        force_trials: trials per target.
        force_timeout: frame-time budget of one MakeContact trial (s).
        traj_side: square side (m).
        traj_speed: tracing speed (m/s).
        traj_trials: runs per mode (open loop, IBVS).
        grasp_objects: objects to grasp.
        grasp_trials: trials per object.
        oracle_grasp_trials: trials per object for the oracle upper bound (None = as many).
        grasp_timeout: frame-time budget of one grasp (s).
        detector: the grasp's detector plugin (``color``; ``truth`` = the sim's ground-truth
            poses, only by name, and the headline says so).
    """

    quick: bool = False
    seed: int = 0
    scene: str | None = None
    estimator: str = "vpecnet"
    variant: str = "light"
    models: tuple[tuple[str, str], ...] = ()
    with_oracle: bool = True
    rate: float | None = None
    latency: float | None = None
    sense: str = "fused"
    width: int = 480
    height: int = 384
    view: int = 0
    workers: int = 1
    experiments: tuple[str, ...] = EXPERIMENTS
    est_sequences: int = 6
    est_frames: int = 40
    force_targets: tuple[float, ...] = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)
    force_trials: int = 10
    force_timeout: float = 30.0
    traj_side: float = 0.08
    traj_speed: float = 0.01
    traj_trials: int = 1
    grasp_objects: tuple[str, ...] = tuple(TABLE_II)
    grasp_trials: int = 10
    oracle_grasp_trials: int | None = None
    grasp_timeout: float = 75.0
    detector: str = "color"
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.estimator not in ESTIMATORS:
            raise InvalidInputError(
                f"unknown estimator {self.estimator!r}; choose one of {', '.join(ESTIMATORS)}"
            )
        bad = sorted(set(self.experiments) - set(EXPERIMENTS) - set(BEYOND))
        if bad:
            raise InvalidInputError(
                f"unknown experiment(s) {', '.join(bad)}; experiments: "
                f"{', '.join(EXPERIMENTS + BEYOND)}"
            )
        if self.rate is not None and not (1.0 <= self.rate <= 60.0):
            raise InvalidInputError(f"rate must be within 1-60 Hz, got {self.rate}")
        if self.latency is not None and not 0.0 <= self.latency < 5.0:
            raise InvalidInputError(f"latency must lie in [0, 5) s, got {self.latency}")
        if self.workers < 1:
            raise InvalidInputError(f"workers must be at least 1, got {self.workers}")
        unknown = sorted(set(self.grasp_objects) - set(TABLE_II))
        if unknown:
            raise InvalidInputError(
                f"unknown object(s) {', '.join(unknown)}; Table II objects: {', '.join(TABLE_II)}"
            )
        for n in ("est_sequences", "est_frames", "force_trials", "traj_trials", "grasp_trials"):
            if getattr(self, n) < 0:
                raise InvalidInputError(f"{n} must not be negative")

    @classmethod
    def preset(cls, quick: bool = False, **overrides: Any) -> ReproduceConfig:
        """The full paper protocol, or (``quick``) the reduced one CI runs in under 5 minutes."""
        base: dict[str, Any] = {"quick": quick}
        if quick:
            base.update(
                est_sequences=1,
                est_frames=12,
                force_targets=(0.0, 1.0, 3.0, 5.0),
                force_trials=1,
                force_timeout=25.0,
                traj_side=0.03,
                traj_speed=0.02,
                traj_trials=1,
                grasp_objects=QUICK_OBJECTS[:1],
                grasp_trials=1,
                grasp_timeout=22.0,
                with_oracle=False,
            )
        base.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**base)

    def rate_for(self, experiment: str) -> float:
        """The camera/control rate (Hz) an experiment runs at."""
        if self.rate is not None:
            return float(self.rate)
        return DEFAULT_RATES[experiment]

    def estimators(self) -> list[str]:
        """The estimators to run, the evaluated one first."""
        if self.estimator == "oracle" or not self.with_oracle:
            return [self.estimator]
        return [self.estimator, "oracle"]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready copy."""
        return dataclasses.asdict(self)


def trial_seed(seed: int, *keys: int) -> int:
    """A trial's own seed from the run seed and its indices (disjoint streams per trial)."""
    return int(np.random.default_rng([int(seed), 7919, *map(int, keys)]).integers(2**31 - 1))


_ESTIMATOR_CACHE: dict[tuple[str, str], PressureEstimator] = {}


def learned_estimator(
    gripper: str, variant: str = "light", models: tuple[tuple[str, str], ...] = ()
) -> PressureEstimator:
    """The bundled VPEC-Net model for ``gripper``, loaded once per process.

    One torch thread: the sim renders on the same cores, and on a busy 2-core box two threads
    were 18x slower per frame than one (3 s vs 0.17 s for the light model).
    """
    model = dict(models).get(gripper, gripper)
    key = (model, variant)
    est = _ESTIMATOR_CACHE.get(key)
    if est is None:
        est = load_estimator("vpecnet", model=model, variant=variant, gripper=gripper, threads=1)
        _ESTIMATOR_CACHE[key] = est
    return est


def learned_backend(
    gripper: str = "tendon", variant: str = "light", models: tuple[tuple[str, str], ...] = ()
) -> str | None:
    """Where the learned estimator runs its network (its ``backend``, e.g. "onnxruntime");
    None when it cannot be loaded."""
    try:
        est = learned_estimator(gripper, variant, models)
    except Exception:  # reported by estimator_available; here only the backend is wanted
        return None
    return str(getattr(est, "backend", "torch"))


def gripper_of(driver: RobotDriver) -> str:
    """The simulated world's gripper ("tendon" unless the driver says otherwise)."""
    return str(getattr(driver, "gripper", "tendon"))


def make_estimator(
    kind: str, driver: RobotDriver, camera: Camera, variant: str = "light",
    models: tuple[tuple[str, str], ...] = (),
) -> PressureEstimator:
    """``kind`` = "vpecnet" (the bundled model for the world's gripper) or "oracle"."""
    if kind == "oracle":
        return load_estimator("oracle", driver=driver, camera=camera)
    if kind == "vpecnet":
        return learned_estimator(gripper_of(driver), variant, models)
    raise InvalidInputError(f"unknown estimator {kind!r}; choose one of {', '.join(ESTIMATORS)}")


def estimator_available(
    kind: str, gripper: str, variant: str = "light", models: tuple[tuple[str, str], ...] = ()
) -> str | None:
    """None when ``kind`` can be loaded for ``gripper``, else the reason it cannot."""
    if kind == "oracle":
        return None
    try:
        learned_estimator(gripper, variant, models)
    except Exception as exc:  # a missing or broken checkpoint is reported, not fatal
        return f"{type(exc).__name__}: {exc}"
    return None


@contextmanager
def sim_world(
    scene: str | None,
    seed: int,
    rate: float,
    view: int = 0,
    width: int = 480,
    height: int = 384,
    camera_options: dict[str, Any] | None = None,
    latency: float | None = None,
    **overrides: Any,
) -> Iterator[tuple[RobotDriver, Camera]]:
    """A fresh simulated world (driver + one camera), closed afterwards; ``latency`` None is
    the honest clock's default."""
    driver = load_driver("sim", scene=scene, seed=seed, control_rate=rate,
                         latency="auto" if latency is None else latency, **overrides)
    with driver:
        camera = load_camera("sim", driver=driver, view=view, width=width, height=height,
                             **(camera_options or {}))
        with camera:
            yield driver, camera


def finite(x: Any) -> float | None:
    """``x`` as a float, or None when missing or not finite (JSON has no NaN)."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def stats(values: Sequence[float]) -> dict[str, float | int | None]:
    """n, mean, std, min, max of the finite values."""
    v = np.array([x for x in values if x is not None and math.isfinite(x)], dtype=np.float64)
    if len(v) == 0:
        return {"n": 0, "mean": None, "std": None, "min": None, "max": None}
    return {
        "n": len(v),
        "mean": float(v.mean()),
        "std": float(v.std()),
        "min": float(v.min()),
        "max": float(v.max()),
    }


def _worker_init() -> None:
    os.environ["VPEC_WORKER"] = "1"
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass


S = TypeVar("S")


def run_trials(
    fn: Callable[[S], dict[str, Any]],
    specs: Sequence[S],
    workers: int = 1,
    desc: str = "trials",
    show_progress: bool = True,
    log_path: str | os.PathLike[str] | None = None,
) -> list[dict[str, Any]]:
    """Run ``fn`` on every spec (in ``workers`` processes when > 1); results in spec order.

    A trial that raises becomes ``{"error": "..."}`` so one broken trial never loses the rest.
    With ``log_path`` each result is appended there as one JSON line the moment it is known, so
    a run stopped half-way keeps what it measured.
    """
    out: list[dict[str, Any] | None] = [None] * len(specs)

    def keep(i: int, rec: dict[str, Any]) -> None:
        out[i] = rec
        if log_path is not None:
            with open(log_path, "a", encoding="utf-8") as f:
                f.write(json.dumps(rec, default=str) + "\n")

    bar = progress(total=len(specs), desc=desc, unit="trial",
                   disable=None if show_progress else True)
    try:
        if workers <= 1 or len(specs) <= 1:
            for i, s in enumerate(specs):
                keep(i, _safe(fn, s))
                bar.update(1)
        else:
            ctx = get_context("spawn")
            with ProcessPoolExecutor(min(workers, len(specs)), mp_context=ctx,
                                     initializer=_worker_init) as pool:
                futs = {pool.submit(_safe, fn, s): i for i, s in enumerate(specs)}
                try:
                    for fut in as_completed(futs):
                        keep(futs[fut], fut.result())
                        bar.update(1)
                except KeyboardInterrupt:
                    _stop_workers(pool)
                    raise
    finally:
        bar.close()
    return [r if r is not None else {"error": "not run"} for r in out]


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """On Ctrl-C or SIGTERM: drop the trials not started and end the workers' simulations now."""
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in list(getattr(pool, "_processes", {}).values()):
        with contextlib.suppress(Exception):
            proc.terminate()


def _safe(fn: Callable[[S], dict[str, Any]], spec: S) -> dict[str, Any]:
    try:
        return fn(spec)
    except KeyboardInterrupt:
        raise
    except Exception as exc:
        import traceback

        return {"error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(limit=4)}
