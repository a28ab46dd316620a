"""Benchmarks behind ``vpec bench``: the estimator, the control loop and the simulated world.

Each benchmark loads what it measures through the registry (never a built-in plugin directly)
and returns a plain dict that also names the machine it ran on. Targets are checked here, by
measurement, not by timed assertions in tests.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from vpec_skills.errors import BackendUnavailableError, CheckpointError, InvalidInputError
from vpec_skills.registry import load_camera, load_driver, load_estimator
from vpec_skills.types import GRIPPERS, Frame


def machine() -> dict[str, Any]:
    """What this benchmark ran on: CPU model, cores, Python, numpy, torch, ONNX Runtime and
    OpenVINO versions, GPU."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    info: dict[str, Any] = {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
    }
    try:
        import torch

        info["torch"] = torch.__version__
        info["torch_threads"] = torch.get_num_threads()
        info["gpu"] = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
    except ImportError:
        info["torch"] = None
    from importlib.metadata import PackageNotFoundError, version

    for runtime in ("onnxruntime", "openvino"):
        try:
            info[runtime] = version(runtime)
        except PackageNotFoundError:
            info[runtime] = None
    return info


def timings(fn: Callable[[], object], n: int, warmup: int = 3) -> dict[str, float]:
    """Call ``fn`` ``n`` times after ``warmup`` calls; rate and latency percentiles in ms."""
    return interleaved({"fn": fn}, n, warmup)["fn"]


def interleaved(
    fns: dict[str, Callable[[], object]], n: int, warmup: int = 3
) -> dict[str, dict[str, float]]:
    """:func:`timings` of several calls taken in turn, one of each per round, so that load
    coming and going on a shared machine falls on all of them alike."""
    for _ in range(warmup):
        for fn in fns.values():
            fn()
    lat = {k: np.empty(n) for k in fns}
    for i in range(n):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            lat[k][i] = time.perf_counter() - t0
    return {k: _stats(v) for k, v in lat.items()}


def _stats(lat: np.ndarray) -> dict[str, float]:
    n = len(lat)
    return {
        "n": float(n),
        "fps": float(n / lat.sum()),
        "mean_ms": float(lat.mean() * 1e3),
        "p50_ms": float(np.percentile(lat, 50) * 1e3),
        "p90_ms": float(np.percentile(lat, 90) * 1e3),
        "p99_ms": float(np.percentile(lat, 99) * 1e3),
    }


def bench_sim(
    n: int = 100, width: int = 480, height: int = 384, scene: str | None = None
) -> dict[str, Any]:
    """Frames per second of the simulated world: step + render + ground-truth pressure."""
    drv = load_driver("sim", scene=scene, seed=0)
    with drv:
        cam = load_camera("sim", driver=drv, view=0, width=width, height=height)
        est = load_estimator("oracle", driver=drv, camera=cam)
        with cam, est:
            drv.move_to("lift", drv.joint_limits()["lift"][0])

            def step() -> None:
                est.estimate(cam.read())

            out: dict[str, Any] = dict(timings(step, n))
    out.update({"width": width, "height": height, "target_fps": 20.0})
    out["meets_target"] = out["fps"] >= 20.0
    return out


def bench_estimator(
    variants: tuple[str, ...] = ("full", "light"),
    n: int = 20,
    width: int = 480,
    height: int = 384,
    threads: int | None = None,
    device: str | None = None,
    models: tuple[str, ...] = ("tendon",),
    backends: tuple[str, ...] = (),
) -> dict[str, Any]:
    """Frames per second of the ``vpecnet`` estimator, batch 1, per model variant and backend.

    Each variant runs each model in ``models`` (a bundled one by gripper, or a checkpoint
    path; their input sizes may differ) on each of ``backends`` (none: the estimator's
    default, the fastest installed). Where no bundled model ships (the full model is too
    large to bundle) an untrained network of the same architecture stands in: the speed is
    the same. A checkpoint path that does not load is an error, not a stand-in; a backend
    that is not installed is reported in its entry. All estimators are loaded first, then
    timed in turn (:func:`interleaved`): end to end, and each stage the estimator names
    (``stages``: crop, normalise, network, decode, warp back), so ``network`` is the network
    alone on the same input. Results are keyed by variant (``file`` for a checkpoint path,
    which names its own variant and runs once), then ``/model`` when more than one model is
    asked for, then ``/backend`` when backends are.
    """
    import torch

    if threads:
        torch.set_num_threads(threads)
    out: dict[str, Any] = {}
    if not models:
        raise InvalidInputError("bench_estimator needs at least one model")
    calls: dict[str, Callable[[], object]] = {}
    with contextlib.ExitStack() as stack:
        for i, variant in enumerate(variants):
            for model in models:
                if model not in GRIPPERS and i:
                    continue
                for backend in backends or (None,):
                    key = "/".join([variant if model in GRIPPERS else "file",
                                    *([model] if len(models) > 1 else []),
                                    *([backend] if backend else [])])
                    if backend == "torch" and model.lower().endswith(".onnx"):
                        out[key] = {"error": "torch does not run .onnx models", "backend": backend}
                        continue
                    try:
                        est, weights = _bench_estimator(variant, model, device, threads, backend)
                    except BackendUnavailableError as exc:
                        out[key] = {"error": str(exc), "backend": backend}
                        continue
                    stack.enter_context(est)
                    frame, scene = bench_frame(getattr(est, "gripper", "tendon"), width, height)
                    out[key] = {
                        "frame": scene,
                        "input_size": list(getattr(est, "input_size", ())),
                        "decoding": str(getattr(est, "decoding", "")),
                        "device": str(getattr(est, "device", device or "cpu")),
                        "backend": str(getattr(est, "backend", "torch")),
                        "precision": str(getattr(est, "precision", "float32")),
                        "weights": weights,
                    }
                    calls[key] = partial(est.estimate, frame)
                    stages = getattr(est, "stages", None)
                    for stage, fn in (stages(frame) if stages else {}).items():
                        calls[f"{key}#{stage}"] = fn
        timed = interleaved(calls, n, warmup=2)
    for name, r in timed.items():
        key, _, stage = name.partition("#")
        if stage:
            out[key].setdefault("stages", {})[stage] = r
        else:
            out[key].update(r)
    out["target_fps_light"] = 30.0
    return out


BENCH_FRAMES = Path(__file__).parent / "data" / "bench"
"""Frames of each simulated gripper pressing the sensor at about 3 N (``<gripper>.png`` and
``.json`` with the homography): a network's output, and so the decoding's work, depends on
what the frame shows, and on random pixels the bundled models press nothing."""


def bench_frame(gripper: str, width: int, height: int) -> tuple[Frame, str]:
    """The frame ``vpec bench estimator`` times, and what it shows: the gripper's bundled
    pressing frame at its size (480 x 384), else random pixels."""
    import cv2

    meta = BENCH_FRAMES / f"{gripper}.json"
    if meta.exists():
        info = json.loads(meta.read_text())
        if tuple(info["size"]) == (width, height):
            img = cv2.imread(str(meta.with_suffix(".png")), cv2.IMREAD_COLOR)
            if img is None:
                raise InvalidInputError(
                    f"cannot read the bench frame {meta.with_suffix('.png')}")
            return (Frame(np.ascontiguousarray(img[..., ::-1]), 0.0, "bench",
                          homography=np.asarray(info["homography"], dtype=np.float64)),
                    f"{gripper} pressing at {info['true_force_n']:.1f} N (sim)")
    rng = np.random.default_rng(0)
    img = rng.integers(0, 255, (height, width, 3), dtype=np.uint8)
    H = np.array([[2000.0, 0, width / 2 - 200], [0, 2000.0, height / 2 - 120], [0, 0, 1]])
    return Frame(img, 0.0, "bench", homography=H), "random pixels"


def _bench_estimator(
    variant: str, model: str, device: str | None, threads: int | None, backend: str | None
) -> tuple[Any, str]:
    """The vpecnet estimator to time, and what its weights are."""
    opts: dict[str, Any] = {"variant": variant, "device": device}
    if threads:
        opts["threads"] = threads
    if backend:
        opts["backend"] = backend
    try:
        est = load_estimator("vpecnet", model=model, **opts)
    except CheckpointError:
        if model not in GRIPPERS:
            raise
        return (load_estimator("vpecnet", model="untrained", **opts),
                "untrained (no bundled model of this variant; timing only)")
    return est, f"bundled {model} model" if model in GRIPPERS else model


def _loop_fixtures(width: int, height: int) -> tuple[Any, Any, Any]:
    """A camera, estimator and driver that cost nothing, so only the loop itself is timed."""
    from vpec_skills.interfaces import Camera, PressureEstimator, RobotDriver
    from vpec_skills.pressure import pixel_area_map
    from vpec_skills.types import Frame, Joint, PressureImage, RobotState

    H = np.array([[2000.0, 0, width / 2 - 200], [0, 2000.0, height / 2 - 120], [0, 0, 1]])
    area = pixel_area_map(H, width, height)
    vv, uu = np.indices((height, width))
    blob = np.exp(-((uu - width * 0.4) ** 2 + (vv - height / 2) ** 2) / 60.0)
    blob += np.exp(-((uu - width * 0.6) ** 2 + (vv - height / 2) ** 2) / 60.0)
    pressure = 20_000.0 * blob
    image = np.zeros((height, width, 3), np.uint8)

    class Replay(Camera):
        def __init__(self) -> None:
            self.t = 0.0

        def read(self) -> Frame:
            self.t += 1 / 30
            return Frame(image, self.t, "bench", homography=H)

    class Fixed(PressureEstimator):
        def estimate(self, frame: Frame) -> PressureImage:
            return PressureImage(pressure, H, area, frame.timestamp, frame.camera)

    class Null(RobotDriver):
        def __init__(self) -> None:
            self.pos = {"lift": 0.5, "arm": 0.2, "base": 0.0, "wrist_yaw": 0.0, "gripper": 0.05}

        def connect(self) -> None: ...
        def state(self) -> RobotState:
            return RobotState(0.0, dict(self.pos), dict.fromkeys(self.pos, 0.0))
        def move_to(self, joint: Joint, value: float) -> None:
            self.pos[joint] = value
        def move_by(self, joint: Joint, delta: float) -> None:
            self.pos[joint] += delta
        def stop(self) -> None: ...
        def joint_limits(self) -> dict[str, tuple[float, float]]:
            return {j: (-10.0, 10.0) for j in self.pos}
        def set_effort_limit(self, joint: Joint, fraction: float) -> None: ...
        def effort_limits(self) -> dict[str, float]:
            return {}
        def wait_until_idle(self, timeout: float) -> bool:
            return True

    return Replay(), Fixed(), Null()


def bench_loop(n: int = 500, width: int = 480, height: int = 384) -> dict[str, Any]:
    """The control loop's own cost per step (filters, controller, safety guard, telemetry), with
    the network excluded: frames and pressure images are replayed at no cost."""
    from vpec_skills.skills import MakeContact, Safety, SkillContext

    cam, est, drv = _loop_fixtures(width, height)
    ctx = SkillContext(driver=drv, camera=cam, estimator=est)
    skill = MakeContact(
        target_force=1e3, tolerance=0.1, max_force=2e3, safety=Safety(max_force=2e3, timeout=1e9)
    )
    skill.start(ctx)
    out: dict[str, Any] = dict(timings(skill.tick, n, warmup=10))
    out["steps"] = len(ctx.trace)
    out["phase"] = skill.phase
    skill.cancel()
    out.update({"width": width, "height": height, "target_ms": 5.0})
    out["meets_target"] = out["mean_ms"] <= 5.0
    return out


def bench_rig(n: int = 20) -> dict[str, Any]:
    """Wall time of one whole MakeContact (2 N) on a fresh ``fake`` rig, loaded by name."""
    from vpec_skills.skills import MakeContact, SkillContext

    ticks: list[int] = []

    def run() -> None:
        drv = load_driver("fake", object_xy=None)
        ctx = SkillContext(drv, load_camera("fake", driver=drv), load_estimator("fake", driver=drv))
        r = MakeContact(target_force=2.0).run(ctx)
        if not r.succeeded:
            raise InvalidInputError(f"MakeContact on the fake rig failed: {r.message}")
        ticks.append(len(r.trace))

    out: dict[str, Any] = dict(timings(run, n, warmup=1))
    out["frames_per_run"] = ticks[-1]
    out["target_ms"] = 1000.0
    out["meets_target"] = out["p90_ms"] < 1000.0
    return out


def _spring_rig(width: int = 160, height: int = 120) -> tuple[Any, Any, Any]:
    """A scripted lock-step rig in which MakeContact can succeed: a lift pressing on a spring.

    The lift's tip meets the table 20 mm below its start; the force is 400 N/m times the
    press, shown as two fingertip pressure blobs. Each camera read advances 1/30 s.
    """
    from vpec_skills.interfaces import Camera, PressureEstimator, RobotDriver
    from vpec_skills.pressure import pixel_area_map
    from vpec_skills.types import Frame, Joint, PressureImage, RobotState

    H = np.array([[1000.0, 0, 10.0], [0, 1000.0, 10.0], [0, 0, 1]])
    area = pixel_area_map(H, width, height)
    vv, uu = np.indices((height, width))
    blob = np.zeros((height, width))
    for u in (width * 0.4, width * 0.6):
        blob += np.exp(-((uu - u) ** 2 + (vv - height / 2) ** 2) / 18.0)
    unit = blob / float((blob * area).sum())
    image = np.zeros((height, width, 3), np.uint8)

    class Spring(RobotDriver):
        def __init__(self) -> None:
            self.pos = {"lift": 0.5, "arm": 0.2, "base": 0.0, "wrist_yaw": 0.0, "gripper": 0.05}
            self.t = 0.0

        def force(self) -> float:
            return 400.0 * max(0.0, 0.48 - self.pos["lift"])

        def connect(self) -> None: ...
        def state(self) -> RobotState:
            return RobotState(self.t, dict(self.pos), dict.fromkeys(self.pos, 0.0))
        def move_to(self, joint: Joint, value: float) -> None:
            self.pos[joint] = value
        def move_by(self, joint: Joint, delta: float) -> None:
            self.pos[joint] += delta
        def stop(self) -> None: ...
        def joint_limits(self) -> dict[str, tuple[float, float]]:
            return {j: (-10.0, 10.0) for j in self.pos}
        def set_effort_limit(self, joint: Joint, fraction: float) -> None: ...
        def effort_limits(self) -> dict[str, float]:
            return {}
        def wait_until_idle(self, timeout: float) -> bool:
            return True

    drv = Spring()

    class Clock(Camera):
        def read(self) -> Frame:
            drv.t += 1 / 30
            return Frame(image, drv.t, "soak", homography=H)

    class Pressing(PressureEstimator):
        def estimate(self, frame: Frame) -> PressureImage:
            return PressureImage(unit * drv.force(), H, area, frame.timestamp, frame.camera)

    return Clock(), Pressing(), drv


def _rss_mb() -> float:
    try:
        with open("/proc/self/status", encoding="utf-8") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _malloc_trim() -> bool:
    """Hand the C heap's free pages back to the OS (glibc ``malloc_trim``); False elsewhere."""
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        libc.malloc_trim(0)
    except (OSError, AttributeError, TypeError):
        return False
    return True


def process_resources(trim: bool = False) -> dict[str, float]:
    """This process's resident memory (MB), open file descriptors and threads (Linux /proc).

    With ``trim``, also ``live_mb``: resident memory once the C heap has handed its free pages
    back to the OS, the memory really in use (glibc keeps freed blocks resident otherwise).
    """
    import threading

    out: dict[str, float] = {"rss_mb": _rss_mb(), "threads_python": float(threading.active_count())}
    try:
        with open("/proc/self/status", encoding="utf-8") as f:
            for line in f:
                if line.startswith("Threads:"):
                    out["threads"] = float(line.split()[1])
        out["fds"] = float(len(os.listdir("/proc/self/fd")))
    except OSError:
        pass
    if trim and _malloc_trim():
        out["live_mb"] = _rss_mb()
    return out


SOAK_BOUNDS = {"live_mb": 20.0, "fds": 0.0, "threads": 0.0}
"""Largest growth soak() accepts from after its warm-up runs to the end: memory in use (MB,
resident after the C heap returns its free pages), open file descriptors and OS threads."""


def _soak_run(rig: str, seed: int) -> tuple[str, int]:
    """One MakeContact run on a fresh rig; its outcome and the driver commands it sent."""
    from vpec_skills.skills import MakeContact, SkillContext

    if rig == "spring":
        cam, est, drv = _spring_rig()
        ctx = SkillContext(driver=drv, camera=cam, estimator=est)
        r = MakeContact(target_force=3.0, tolerance=0.3, max_force=8.0).run(ctx)
        return f"{r.status} {r.reason}", len(r.trace)
    with contextlib.ExitStack() as stack:
        sdrv = stack.enter_context(load_driver("sim", seed=seed, scene="tendon_table"))
        scam = stack.enter_context(load_camera("sim", driver=sdrv, view=0, width=160,
                                               height=128))
        sest = stack.enter_context(load_estimator("oracle", driver=sdrv, camera=scam))
        ctx = SkillContext(driver=sdrv, camera=scam, estimator=sest)
        r = MakeContact(target_force=3.0, tolerance=0.3, max_force=8.0).run(ctx)
    return f"{r.status} {r.reason}", len(r.trace)


def soak(runs: int = 500, rig: str = "spring", warmup: int = 5,
         sample_every: int = 50) -> dict[str, Any]:
    """Run MakeContact ``runs`` times in this process and measure what grows.

    Each run builds a fresh rig (``spring``: the scripted rig of :func:`_spring_rig`;
    ``sim``: the sim driver, its camera at 160 x 128 and the oracle, through the registry),
    runs the skill under the default safety guard (a watchdog thread per driver command) and
    closes the rig. Resident memory (as the OS sees it, and in use: see
    :func:`process_resources`), open file descriptors and threads are sampled after ``warmup``
    runs (caches and lazy imports settle there) and every ``sample_every`` runs; the growth from
    the first sample to the last is checked against :data:`SOAK_BOUNDS`.
    """
    import gc
    import threading

    if rig not in ("spring", "sim"):
        raise InvalidInputError(f"soak rig must be 'spring' or 'sim', got {rig!r}")
    if runs < 1 or warmup < 0 or sample_every < 1:
        raise InvalidInputError("soak needs runs >= 1, warmup >= 0 and sample_every >= 1")
    started = threading.Thread.start
    count = [0]

    def counting_start(self: threading.Thread) -> None:
        count[0] += 1
        started(self)

    outcomes: dict[str, int] = {}
    samples: list[dict[str, float]] = []
    peak_threads = 0.0
    frames = 0
    t0 = time.perf_counter()
    threading.Thread.start = counting_start  # type: ignore[method-assign]
    try:
        for i in range(warmup + runs):
            outcome, n = _soak_run(rig, i)
            frames += n
            if i >= warmup:
                outcomes[outcome] = outcomes.get(outcome, 0) + 1
            peak_threads = max(peak_threads, process_resources().get("threads", 0.0))
            k = i - warmup + 1
            if i + 1 == warmup or (k > 0 and (k % sample_every == 0 or k == runs)):
                for t in threading.enumerate():
                    if t.name.startswith("vpec-call:"):
                        t.join(1.0)  # a watchdog thread that has returned, still exiting
                gc.collect()
                samples.append({"run": float(max(k, 0)), **process_resources(trim=True)})
    finally:
        threading.Thread.start = started  # type: ignore[method-assign]
    if warmup == 0:
        samples.insert(0, {"run": 0.0, **samples[0]})
    first, last = samples[0], samples[-1]
    growth: dict[str, float] = {
        k: last[k] - first[k] for k in ("live_mb", "rss_mb", "fds", "threads") if k in first
    }
    return {
        "rig": rig,
        "runs": runs,
        "warmup": warmup,
        "frames": frames,
        "wall_s": round(time.perf_counter() - t0, 1),
        "outcomes": outcomes,
        "threads_started": count[0],
        "peak_threads": peak_threads,
        "start": first,
        "end": last,
        "growth": growth,
        "bounds": dict(SOAK_BOUNDS),
        "within_bounds": all(growth.get(k, 0.0) <= b for k, b in SOAK_BOUNDS.items()),
        "samples": samples,
        "machine": machine(),
    }
