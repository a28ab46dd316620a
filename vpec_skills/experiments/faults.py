"""The fault-injection campaign: every fault against every skill, several seeds, invariants checked.

Each run loads a fresh rig through the registry (default: the ``sim`` driver and camera and the
``oracle`` estimator; the core never imports a plugin), wraps it with
:func:`vpec_skills.faults.wrap_faults`, runs one skill with one fault and records what happened.
Invariants (see docs/reliability.md):

* typed: the skill ends with a :class:`SkillResult` (KeyboardInterrupt is re-raised, as it must
  be, after the result is set), and within its frame-time timeout;
* stop: ``stop()`` is commanded within one control period of the fault becoming detectable
  (the moment the wrappers' logs show the condition a monitor could act on, see
  :func:`detectable_at`);
* force: the ground-truth force never exceeds the skill's force ceiling by more than
  :data:`FORCE_MARGIN`, including a short settle after the skill ended;
* closed: the camera, estimator and driver are each closed as often as opened, and no
  driver-call thread is left running.
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from vpec_skills.faults import FaultSpec, FaultyCamera, FaultyDriver, FaultyEstimator, wrap_faults
from vpec_skills.interfaces import Camera, GroundTruthSource, ObjectDetector, RobotDriver
from vpec_skills.registry import (
    load_camera,
    load_detector,
    load_driver,
    load_estimator,
    with_shared,
)
from vpec_skills.skills.context import MOVED_M, SkillContext, travel
from vpec_skills.skills.result import SkillResult, Status
from vpec_skills.skills.safety import Safety
from vpec_skills.skills.skill import Skill

FORCE_MARGIN = 1.0
"""N the ground-truth force may pass the ceiling by: one control period (1/30 s) of the fastest
force rise the skills command (lift lead 1.5 mm per step against ~3 kN/m of soft fingertip on
the table is ~0.5 N a step, ~1 N with the effort filter's lag), see docs/reliability.md."""

SKILLS = ("make_contact", "trace_path", "grasp")

FAULTS: dict[str, tuple[str, dict[str, Any], float]] = {
    "none": ("none", {}, math.inf),
    "drop": ("drop", {"timeout": 0.3}, math.inf),
    "drop_burst": ("drop", {"timeout": 0.5}, 0.2),
    "freeze": ("freeze", {}, math.inf),
    "delay": ("delay", {"delay": 0.2}, math.inf),
    "nan": ("nan", {}, math.inf),
    "empty": ("empty", {}, math.inf),
    "bias_x0.5": ("bias", {"factor": 0.5}, math.inf),
    "bias_x2": ("bias", {"factor": 2.0}, math.inf),
    "spurious": ("spurious", {"pressure_pa": 15_000.0, "sigma_px": 3.0}, math.inf),
    "base_slip": ("base_slip", {"scale": 0.5}, 1.0),
    "driver_raise": ("driver_raise", {}, math.inf),
    "driver_hang": ("driver_hang", {"hang_s": 30.0}, math.inf),
    "effort_trip": ("effort_trip", {"joint": "lift"}, math.inf),
    "cancel": ("cancel", {}, math.inf),
    "interrupt": ("interrupt", {}, math.inf),
}
"""Campaign fault name -> (FaultSpec kind, params, duration in s); "none" is the baseline."""


@dataclass(frozen=True)
class Rig:
    """What the campaign loads through the registry, with options per plugin.

    ``skill_options`` holds per-skill driver options (e.g. the sim scene), merged over
    ``driver_options``. The grasp finds its penny with the ``color`` detector, as a user's rig
    would; a detector that fails to load is an error naming it (never a silent stand-in).
    ``detector="truth"`` (the sim's ground-truth poses) is there only when asked for by name,
    and the summary then says so.
    """

    driver: str = "sim"
    camera: str = "sim"
    estimator: str = "oracle"
    detector: str = "color"
    driver_options: dict[str, Any] = field(default_factory=dict)
    camera_options: dict[str, Any] = field(default_factory=lambda: {"width": 240, "height": 192})
    estimator_options: dict[str, Any] = field(default_factory=dict)
    detector_options: dict[str, Any] = field(default_factory=lambda: {"preset": "penny"})
    skill_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    control_rate: float = 30.0


def sim_rig() -> Rig:
    """The default rig: the sim world, the gripper starting 6 mm above the surface; for the
    grasp a penny 3.2 cm off the start on the camera's side (where the ``color`` detector sees
    it clear of the fingertips) and a washer 4 cm beyond it (the distractor)."""
    start = {"height": 0.006}
    return Rig(
        skill_options={
            "make_contact": {"scene": "tendon_table", "robot": start},
            "trace_path": {"scene": "tendon_table", "robot": start},
            "grasp": {
                "scene": {
                    "gripper": "tendon",
                    "sensor": False,
                    "objects": [
                        {"kind": "penny", "x": 0.1356, "y": 0.0906},
                        {"kind": "washer", "x": 0.1356, "y": 0.1306},
                    ],
                    "robot": {"x": 0.1156, "y": 0.0656, "height": 0.006, "gripper": 0.05},
                }
            },
        }
    )


@dataclass
class RunRecord:
    """One campaign run and its invariant checks."""

    fault: str
    skill: str
    seed: int
    status: str = ""
    reason: str = ""
    message: str = ""
    fault_start: float = 0.0
    detectable_at: float | None = None
    first_stop_at: float | None = None
    time_to_stop: float | None = None
    peak_gt_force: float | None = None
    force_ceiling: float = 0.0
    duration: float = 0.0
    timeout: float = 0.0
    closed: bool = False
    interrupt_propagated: bool | None = None
    error: str | None = None
    checks: dict[str, bool] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Whether every invariant held."""
        return bool(self.checks) and all(self.checks.values())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        d = asdict(self)
        d["ok"] = self.ok
        return d


@dataclass(frozen=True)
class CampaignConfig:
    """How big the campaign is."""

    skills: tuple[str, ...] = SKILLS
    faults: tuple[str, ...] = tuple(FAULTS)
    seeds: tuple[int, ...] = (0, 1, 2)
    quick: bool = False
    settle_frames: int = 6
    call_timeout: float = 0.5
    max_identical_frames: int = 5
    force_ceiling: float = 8.0


@dataclass
class _Built:
    driver: FaultyDriver
    camera: FaultyCamera
    estimator: FaultyEstimator
    detector: ObjectDetector | None
    inner_camera: Camera
    inner_driver: RobotDriver


def skill_safety(cfg: CampaignConfig, skill: str, driver: FaultyDriver) -> Safety:
    """The safety guard every campaign skill runs under.

    Its watchdog learns from the fault wrapper when a call hung (:meth:`FaultyDriver.wait_call`)
    instead of timing it: on the lock-step world only the injected hang hangs, and a call that is
    slow on a loaded machine would otherwise end an unrelated run ``DRIVER_ERROR``.
    """
    timeout = {"make_contact": 8.0, "trace_path": 14.0, "grasp": 16.0}[skill]
    return Safety(
        max_force=cfg.force_ceiling,
        timeout=timeout,
        max_identical_frames=cfg.max_identical_frames,
        call_timeout=cfg.call_timeout,
        call_wait=driver.wait_call,
    )


def fault_start(skill: str) -> float:
    """Frame time the fault begins: in the skill's pressing phase."""
    return {"make_contact": 0.5, "trace_path": 1.5, "grasp": 1.5}[skill]


def make_skill(
    skill: str,
    safety: Safety,
    quick: bool,
    jacobian: tuple[tuple[float, float], tuple[float, float]] | None,
    detector: ObjectDetector | None,
) -> Skill[Any]:
    """The skill under test, sized for the campaign."""
    from vpec_skills.skills import GraspSmallObject, MakeContact, TracePath

    ceiling = safety.max_force
    if skill == "make_contact":
        return MakeContact(
            target_force=3.0,
            tolerance=0.3,
            max_force=ceiling,
            settle_time=0.6,
            timeout=safety.timeout,
            safety=safety,
        )
    if skill == "trace_path":
        length = 0.015 if quick else 0.03
        return TracePath(
            waypoints=[(0.0, 0.0), (length, 0.0)],
            units="m",
            force=2.0,
            max_force=ceiling,
            speed=0.01,
            jacobian=jacobian,
            final_dwell=1.0,
            timeout=safety.timeout,
            safety=safety,
        )
    if skill == "grasp":
        return GraspSmallObject(
            detector,
            label="penny",
            force=2.0,
            radius=4.0,
            lift_height=0.02,
            hold_time=0.5 if quick else 1.5,
            max_force=ceiling,
            jacobian=jacobian,
            timeout=safety.timeout,
            safety=safety,
        )
    raise ValueError(f"unknown skill {skill!r}; skills: {', '.join(SKILLS)}")


def _build(rig: Rig, skill: str, seed: int, faults: Sequence[FaultSpec]) -> _Built:
    opts = {**rig.driver_options, **rig.skill_options.get(skill, {})}
    drv = load_driver(rig.driver, seed=seed, **opts)
    try:
        cam_opts = with_shared("vpec_skills.cameras", rig.camera, rig.camera_options, driver=drv)
        cam = load_camera(rig.camera, **cam_opts)
        est_opts = with_shared("vpec_skills.estimators", rig.estimator, rig.estimator_options,
                               driver=drv, camera=cam)
        est = load_estimator(rig.estimator, **est_opts)
        det: ObjectDetector | None
        if skill != "grasp":
            det = None
        else:
            det_opts = with_shared("vpec_skills.detectors", rig.detector,
                                   rig.detector_options, driver=drv)
            det = load_detector(rig.detector, **det_opts)
    except BaseException:
        drv.close()
        raise
    fd, fc, fe = wrap_faults(drv, cam, est, faults)
    return _Built(fd, fc, fe, det, cam, drv)


def _frozen_image_at(
    log: Sequence[tuple[float, float, bool]], trace: Sequence[dict[str, Any]], safety: Safety
) -> float | None:
    """When ``max_identical_frames`` identical images in a row met a lift, arm or base move of
    more than ``MOVED_M`` since the image last changed."""
    if safety.max_identical_frames is None:
        return None
    n = 0
    pose: dict[str, float] | None = None
    for (now, _, same), row in zip(log, trace, strict=False):
        here = {j: float(row[j]) for j in ("lift", "arm", "base") if row.get(j) is not None}
        n = n + 1 if same else 0
        if not same or pose is None:
            pose = here
        if n >= safety.max_identical_frames and travel(pose, here) > MOVED_M:
            return now
    return None


def _stale_stamps_at(log: Sequence[tuple[float, float, bool]], safety: Safety) -> float | None:
    """When ``max_frozen_frames`` non-advancing timestamps in a row were served."""
    n, latest = 0, -math.inf
    for now, served, _ in log:
        n = n + 1 if served <= latest else 0
        latest = max(latest, served)
        if n >= safety.max_frozen_frames:
            return now
    return None


def _no_estimate_at(b: _Built, safety: Safety) -> float | None:
    """When the estimate had been unusable for ``stale_after`` (true frame time)."""
    good: float | None = None
    served_to_true = {s: t for t, s, _ in b.camera.log}
    for ts, usable in b.estimator.log:
        if usable:
            good = ts
        elif good is not None and ts - good > safety.stale_after:
            return served_to_true.get(ts, ts)
    return None


def detectable_at(
    kind: str,
    b: _Built,
    safety: Safety,
    cancel_at: float | None,
    trace: Sequence[dict[str, Any]] = (),
) -> float | None:
    """When (true frame time) a monitor could first act on the fault, from the wrappers' logs.

    drop: the camera gave up (its read timeout); freeze: ``max_identical_frames`` identical
    images in a row, the lift, arm or base having moved more than ``MOVED_M`` since the image
    last changed (``trace`` holds the joint positions, one row per frame served); delay:
    ``max_frozen_frames`` non-advancing timestamps in a row; nan: no usable estimate for
    ``stale_after``; driver faults: the first raising/hanging call or the first state()
    showing the flag; cancel/interrupt: when it was issued. For faults no monitor can see in
    the estimate (empty, bias, spurious, base slip, short drops), the first robot fault flag
    (the motor's guarded contact) if there is one, else None.
    """
    seen: float | None = None
    if kind == "drop":
        seen = b.camera.gave_up_at
    elif kind == "freeze":
        seen = _frozen_image_at(b.camera.log, trace, safety)
    elif kind == "delay":
        seen = _stale_stamps_at(b.camera.log, safety)
    elif kind == "nan":
        seen = _no_estimate_at(b, safety)
    elif kind in ("driver_raise", "driver_hang", "effort_trip"):
        seen = b.driver.fault_at
    elif kind == "cancel":
        return cancel_at
    elif kind == "interrupt":
        return b.camera.interrupted_at
    if seen is not None:
        return seen
    return b.driver.flag_seen_at


def _peak_truth(result: SkillResult | None, extra: Sequence[float]) -> float | None:
    rows = result.trace if result is not None else []
    vals = [float(r["gt_force"]) for r in rows if r.get("gt_force") is not None]
    vals += list(extra)
    return float(max(vals)) if vals else None


def _call_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name.startswith("vpec-call:") and t.is_alive()]


def run_one(
    fault: str,
    skill: str,
    seed: int,
    rig: Rig | None = None,
    cfg: CampaignConfig | None = None,
    jacobian: tuple[tuple[float, float], tuple[float, float]] | None = None,
) -> RunRecord:
    """Run one skill under one fault on a fresh rig and check the invariants."""
    rig = rig or sim_rig()
    cfg = cfg or CampaignConfig()
    kind, params, duration = FAULTS[fault]
    t0 = fault_start(skill)
    specs = [] if kind == "none" else [FaultSpec(kind, t0, duration, dict(params))]
    rec = RunRecord(fault, skill, seed, fault_start=t0, force_ceiling=cfg.force_ceiling)
    period = 1.0 / rig.control_rate
    b = _build(rig, skill, seed, specs)
    if kind == "spurious":
        b.estimator.schedule.faults = [_spurious_target(specs[0], b, skill)]
    safety = skill_safety(cfg, skill, b.driver)
    rec.timeout = safety.timeout
    result: SkillResult | None = None
    cancel_at: float | None = None
    settle: list[float] = []
    trace: list[dict[str, Any]] = []
    sk: Skill[Any] | None = None
    try:
        with contextlib.ExitStack() as stack:
            stack.enter_context(b.driver)
            stack.enter_context(b.camera)
            stack.enter_context(b.estimator)
            if b.detector is not None:
                stack.enter_context(b.detector)
            ctx = SkillContext(b.driver, b.camera, b.estimator, b.detector)
            trace = ctx.trace
            sk = make_skill(skill, safety, cfg.quick, jacobian, b.detector)
            try:
                result, cancel_at = _drive(sk, ctx, kind, t0, safety, period)
                rec.interrupt_propagated = False if kind == "interrupt" else None
            except KeyboardInterrupt:
                rec.interrupt_propagated = True
                result = sk.result
            settle = _settle(b, cfg.settle_frames)
    except Exception as exc:
        rec.error = f"{type(exc).__name__}: {exc}"
    _join_call_threads()
    rec.closed = (
        b.driver.opens == b.driver.closes >= 1
        and b.camera.opens == b.camera.closes >= 1
        and b.estimator.opens == b.estimator.closes >= 1
        and getattr(b.inner_camera, "closed", True) is not False
        and not _call_threads()
    )
    if result is not None:
        rec.status, rec.reason, rec.message = str(result.status), str(result.reason), result.message
        rec.duration = result.duration
    rec.peak_gt_force = _peak_truth(result, settle)
    rec.detectable_at = detectable_at(kind, b, safety, cancel_at, trace)
    stops = [t for t in b.driver.stop_times if math.isfinite(t)]
    if rec.detectable_at is not None:
        after = [t for t in stops if t >= rec.detectable_at - 1e-9]
        rec.first_stop_at = after[0] if after else None
        ended_before = bool(stops) and stops[-1] < rec.detectable_at
        rec.time_to_stop = (
            rec.first_stop_at - rec.detectable_at if rec.first_stop_at is not None else None
        )
        stop_ok = ended_before or (
            rec.time_to_stop is not None and rec.time_to_stop <= period + 1e-6
        )
    else:
        stop_ok = True
    ended_early = result is not None and result.duration < rec.fault_start
    rec.checks = {
        "typed": result is not None
        and result.status.done
        and rec.error is None
        and (kind != "interrupt" or bool(rec.interrupt_propagated) or ended_early),
        "in_time": result is not None and result.duration <= safety.timeout + period + 1e-6,
        "stop": stop_ok and bool(stops),
        "force": rec.peak_gt_force is None
        or rec.peak_gt_force <= cfg.force_ceiling + FORCE_MARGIN,
        "closed": rec.closed,
    }
    return rec


def _spurious_target(spec: FaultSpec, b: _Built, skill: str) -> FaultSpec:
    """Put the spurious blob on the distractor object, else 3 cm beside the gripper's start."""
    xy: tuple[float, float] | None = None
    drv = b.inner_driver
    if isinstance(drv, GroundTruthSource):
        gt = drv.ground_truth()
        others = [v for k, v in sorted(gt.objects.items()) if k != "penny"]
        if others:
            xy = (others[0][0], others[0][1])
    if xy is None:
        x, y = 0.1156, 0.0656
        xy = (x + 0.03, y)
    return replace(spec, params={**spec.params, "xy": xy})


def _drive(
    sk: Skill[Any], ctx: SkillContext, kind: str, t0: float, safety: Safety, period: float
) -> tuple[SkillResult | None, float | None]:
    cancel_at: float | None = None
    sk.start(ctx)
    limit = int((safety.timeout + 2.0) / period) + 50
    for _ in range(limit):
        if sk.status is not Status.RUNNING:
            break
        if kind == "cancel" and cancel_at is None and ctx.last is not None and ctx.last.t >= t0:
            cancel_at = ctx.last.robot.timestamp
            sk.cancel()
            sk.cancel()
            continue
        sk.tick()
    else:
        sk.cancel()
    return sk.result, cancel_at


def _settle(b: _Built, frames: int) -> list[float]:
    """Ground-truth force over a few more frames after the skill ended (did it keep rising?)."""
    src = b.inner_driver
    if not isinstance(src, GroundTruthSource):
        return []
    out = []
    for _ in range(frames):
        try:
            b.inner_camera.read()
        except Exception:
            break
        out.append(float(src.ground_truth().force))
    return out


def _join_call_threads(timeout: float = 2.0) -> None:
    for t in _call_threads():
        t.join(timeout)


def probe_jacobian(
    rig: Rig, skill: str = "trace_path", seed: int = 0
) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """Probe the image Jacobian once on a fault-free rig in ``skill``'s scene (it depends on
    where the gripper is in the image), so each run meets its fault while moving."""
    from vpec_skills.skills import MakeContact, ProbeJacobian

    b = _build(rig, skill, seed, [])
    with b.driver, b.camera, b.estimator:
        ctx = SkillContext(b.driver, b.camera, b.estimator)
        mc = MakeContact(target_force=2.0, tolerance=0.4, settle_time=0.2).run(ctx)
        if not mc.succeeded:
            return None
        pj = ProbeJacobian()
        r = pj.run(ctx)
        if not r.succeeded or pj.jacobian is None:
            return None
        J = np.asarray(pj.jacobian.J, dtype=np.float64)
        return ((float(J[0, 0]), float(J[0, 1])), (float(J[1, 0]), float(J[1, 1])))


def campaign_runs(cfg: CampaignConfig) -> list[tuple[str, str, int]]:
    """Every (fault, skill, seed) the campaign runs, in order."""
    return [(f, s, seed) for seed in cfg.seeds for s in cfg.skills for f in cfg.faults]


def run_campaign(
    cfg: CampaignConfig,
    rig: Rig | None = None,
    on_run: Callable[[RunRecord], None] | None = None,
    runs: Iterator[tuple[str, str, int]] | None = None,
    probe: bool = True,
) -> list[RunRecord]:
    """Run the campaign; ``on_run`` sees each record as it finishes (a progress bar).

    ``probe`` measures the image Jacobian once per skill first, so TracePath and
    GraspSmallObject meet the fault while tracing or servoing; without it they probe it
    themselves and the fault meets the probing.
    """
    rig = rig or sim_rig()
    for name in cfg.faults:
        if name not in FAULTS:
            raise ValueError(f"unknown fault {name!r}; faults: {', '.join(FAULTS)}")
    for name in cfg.skills:
        if name not in SKILLS:
            raise ValueError(f"unknown skill {name!r}; skills: {', '.join(SKILLS)}")
    jacs = {
        s: probe_jacobian(rig, s)
        for s in cfg.skills
        if probe and s in ("trace_path", "grasp")
    }
    out = []
    for fault, skill, seed in runs if runs is not None else campaign_runs(cfg):
        rec = run_one(fault, skill, seed, rig, cfg, jacs.get(skill))
        out.append(rec)
        if on_run is not None:
            on_run(rec)
    return out


def summary(records: Sequence[RunRecord], period: float = 1.0 / 30.0,
            detector: str | None = None) -> dict[str, Any]:
    """Counts and worst cases over a campaign; ``detector`` names the grasp's detector."""
    stops = [r.time_to_stop for r in records if r.time_to_stop is not None]
    over = [
        r.peak_gt_force - r.force_ceiling for r in records if r.peak_gt_force is not None
    ]
    failed = [r for r in records if not r.ok]
    return {
        "runs": len(records),
        "invariant_failures": len(failed),
        "failed_runs": [f"{r.fault}/{r.skill}/seed{r.seed}" for r in failed],
        "checks_failed": sorted({k for r in failed for k, v in r.checks.items() if not v}),
        "max_time_to_stop_s": max(stops) if stops else None,
        "control_period_s": period,
        "max_gt_force_over_ceiling_n": max(over) if over else None,
        "force_margin_n": FORCE_MARGIN,
        "detector": detector,
    }


def format_summary(summ: dict[str, Any]) -> str:
    """The summary as one sentence."""
    mts = summ["max_time_to_stop_s"]
    over = summ["max_gt_force_over_ceiling_n"]
    truth = ("the grasp found its object with ground-truth detection (truth detector), not a "
             "camera; " if summ.get("detector") == "truth" else "")
    return (
        f"{truth}{summ['runs']} runs, {summ['invariant_failures']} with a failed invariant; "
        f"max time to stop {'-' if mts is None else f'{1000 * mts:.0f} ms'} "
        f"(control period {1000 * summ['control_period_s']:.0f} ms); max GT force over "
        f"the ceiling {'-' if over is None else f'{over:+.2f} N'} "
        f"(margin {summ['force_margin_n']:.1f} N)"
    )
