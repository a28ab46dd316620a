"""The skill probe: what an estimator reads where the skills need it right.

Per-pixel figures (VPEC's Table I) average over whole held-out sequences; a skill instead acts
on the *total force* of every frame, and one confident phantom in the air stops it. The probe
holds the gripper still at set heights above the surface (the true force is 0) and then presses
it to set true forces, in the skills' own scenes (the plain table without a sensor, and the
Sensel pad), at several positions, wrist angles and apertures, seen by the rig's cameras, and
compares the estimator's force with the truth:

- *phantom rate*: air frames whose estimate reaches ``contact_n`` (the force filter's
  ``contact_on``, 0.25 N): the skill would take them for contact;
- *miss rate*: pressed frames that do not;
- *force error*: median ``|estimate - truth| / truth`` over the pressed frames.

Any estimator plugin can be probed (``vpec sim probe --estimator NAME``); the oracle reads
exactly 0 in the air and the truth in contact, so its rates are 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from vpec_skills.errors import InvalidInputError
from vpec_skills.interfaces import PressureEstimator
from vpec_skills.types import check_gripper

SURFACES = ("table", "sensor")
"""``table``: the skills' plain table without a sensor (the demo's); ``sensor``: the pad."""

EstimatorFactory = Callable[[Any, Any], PressureEstimator]
"""Builds the estimator for a (driver, camera) pair; called once per probe pose."""


@dataclass(frozen=True)
class ProbeConfig:
    """What the probe measures.

    Attributes:
        gripper: "tendon" or "pneumatic".
        heights_m: fingertip heights above the surface to hold still at (m, > 0).
        forces_n: true forces to press to, in increasing order (N, > 0).
        surfaces: any of :data:`SURFACES`.
        poses: positions / wrist angles / apertures per surface.
        views: rig cameras (0-3) that look at each held pose.
        contact_n: estimated force (N) a skill takes for contact.
        seed: seeds the poses and the worlds.
        settle_s: simulated time to let the gripper settle at each stop (s).
    """

    gripper: str = "tendon"
    heights_m: tuple[float, ...] = (0.04, 0.02, 0.01, 0.005, 0.0025)
    forces_n: tuple[float, ...] = (1.0, 3.0, 6.0)
    surfaces: tuple[str, ...] = SURFACES
    poses: int = 3
    views: tuple[int, ...] = (0, 1, 2, 3)
    contact_n: float = 0.25
    seed: int = 0
    settle_s: float = 0.3

    def __post_init__(self) -> None:
        check_gripper(self.gripper)
        if not self.heights_m and not self.forces_n:
            raise InvalidInputError("probe: give at least one height or one force")
        if any(not (h > 0 and math.isfinite(h)) for h in self.heights_m):
            raise InvalidInputError(f"probe heights must be > 0 m, got {self.heights_m}")
        if any(not (f > 0 and math.isfinite(f)) for f in self.forces_n):
            raise InvalidInputError(f"probe forces must be > 0 N, got {self.forces_n}")
        if list(self.forces_n) != sorted(self.forces_n):
            raise InvalidInputError(f"probe forces must increase, got {self.forces_n}")
        bad = [s for s in self.surfaces if s not in SURFACES]
        if bad or not self.surfaces:
            raise InvalidInputError(f"probe surfaces must be among {SURFACES}, got {bad or '()'}")
        if self.poses < 1:
            raise InvalidInputError(f"probe poses must be >= 1, got {self.poses}")
        if not self.views or any(v not in (0, 1, 2, 3) for v in self.views):
            raise InvalidInputError(f"probe views must be rig cameras 0-3, got {self.views}")
        if not self.contact_n > 0:
            raise InvalidInputError(f"probe contact_n must be > 0 N, got {self.contact_n}")


@dataclass
class ProbeSample:
    """One frame: where the gripper was and what was read."""

    surface: str
    pose: int
    view: int
    kind: str
    """``air`` (held at a height) or ``press`` (pressed to a force)."""
    setpoint: float
    """The height (m) or force (N) asked for."""
    gap_m: float
    """The lowest fingertip's true height above the surface (m; <= 0 in contact)."""
    true_n: float
    estimate_n: float


@dataclass
class ProbeResult:
    """All samples and the figures drawn from them (see the module doc)."""

    config: ProbeConfig
    samples: list[ProbeSample] = field(default_factory=list)

    def _of(self, kind: str) -> list[ProbeSample]:
        return [s for s in self.samples if s.kind == kind]

    def summary(self) -> dict[str, Any]:
        """Phantom rate, miss rate and force error overall, per height and per force."""
        c = self.config.contact_n
        air, press = self._of("air"), self._of("press")
        out: dict[str, Any] = {
            "frames": len(self.samples),
            "phantom_rate": _rate([s.estimate_n >= c for s in air]),
            "miss_rate": _rate([s.estimate_n < c for s in press]),
            "force_error": _median([abs(s.estimate_n - s.true_n) / s.true_n for s in press
                                    if s.true_n > 0]),
            "per_height": {},
            "per_force": {},
        }
        for h in self.config.heights_m:
            mine = [s for s in air if s.setpoint == h]
            out["per_height"][f"{h:g}"] = {
                "frames": len(mine),
                "phantom_rate": _rate([s.estimate_n >= c for s in mine]),
                "mean_estimate_n": _mean([s.estimate_n for s in mine]),
                "max_estimate_n": max((s.estimate_n for s in mine), default=math.nan),
            }
        for f in self.config.forces_n:
            mine = [s for s in press if s.setpoint == f]
            out["per_force"][f"{f:g}"] = {
                "frames": len(mine),
                "miss_rate": _rate([s.estimate_n < c for s in mine]),
                "mean_true_n": _mean([s.true_n for s in mine]),
                "mean_estimate_n": _mean([s.estimate_n for s in mine]),
                "force_error": _median([abs(s.estimate_n - s.true_n) / s.true_n for s in mine
                                        if s.true_n > 0]),
            }
        return out

    def to_dict(self) -> dict[str, Any]:
        """Configuration, summary and every sample (JSON-ready)."""
        return {
            "config": asdict(self.config),
            "summary": self.summary(),
            "samples": [asdict(s) for s in self.samples],
        }


def _rate(flags: list[bool]) -> float:
    return float(np.mean(flags)) if flags else math.nan


def _mean(v: list[float]) -> float:
    return float(np.mean(v)) if v else math.nan


def _median(v: list[float]) -> float:
    return float(np.median(v)) if v else math.nan


def _poses(cfg: ProbeConfig) -> list[dict[str, float]]:
    from vpec_sim.campaign import APERTURE_M, WORKSPACE

    rng = np.random.default_rng([cfg.seed, 4242])
    lo, hi = APERTURE_M[cfg.gripper]["open"]
    return [
        {
            "x": float(rng.uniform(*WORKSPACE[0])),
            "y": float(rng.uniform(*WORKSPACE[1])),
            "wrist_yaw": float(rng.uniform(-0.7, 0.7)),
            "gripper": float(rng.uniform(lo, hi)),
        }
        for _ in range(cfg.poses)
    ]


def run_probe(
    make_estimator: EstimatorFactory,
    cfg: ProbeConfig | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> ProbeResult:
    """Hold and press the gripper as ``cfg`` says and read each view with the estimator.

    Args:
        make_estimator: ``(driver, camera) -> estimator``, called once per (surface, pose); the
            estimator is closed after that pose.
        cfg: what to measure (default :class:`ProbeConfig`).
        progress: called with (done, total) stops after each one.
    """
    from vpec_sim.camera import SimCamera
    from vpec_sim.driver import SimDriver

    cfg = cfg or ProbeConfig()
    res = ProbeResult(cfg)
    stops = len(cfg.heights_m) + len(cfg.forces_n)
    total, done = len(cfg.surfaces) * cfg.poses * stops, 0
    start_h = max(cfg.heights_m, default=0.02)
    for surface in cfg.surfaces:
        for k, pose in enumerate(_poses(cfg)):
            drv = SimDriver(f"{cfg.gripper}_{surface}", seed=cfg.seed + k,
                            robot={**pose, "height": start_h})
            drv.connect()
            cams = [SimCamera(drv, view=v) for v in cfg.views]
            est = make_estimator(drv, cams[0])
            try:
                contact_lift = drv.state().positions["lift"] - start_h
                for h in sorted(cfg.heights_m, reverse=True):
                    drv.move_to("lift", contact_lift + h)
                    drv.wait_until_idle(5.0)
                    drv.advance(cfg.settle_s)
                    res.samples += _read(drv, cams, est, cfg.views, (surface, k, "air", h))
                    done += 1
                    if progress:
                        progress(done, total)
                for f in cfg.forces_n:
                    drv.press_until(f)
                    drv.advance(cfg.settle_s)
                    if drv.state().faults:
                        drv.clear_faults()
                    res.samples += _read(drv, cams, est, cfg.views, (surface, k, "press", f))
                    done += 1
                    if progress:
                        progress(done, total)
            finally:
                est.close()
                for cam in cams:
                    cam.close()
                drv.close()
    return res


def _read(drv: Any, cams: list[Any], est: PressureEstimator, views: tuple[int, ...],
          where: tuple[str, int, str, float]) -> list[ProbeSample]:
    """One sample per view of the gripper as it is now; ``where`` = (surface, pose, kind,
    setpoint)."""
    surface, pose, kind, setpoint = where
    gap = float(drv.world.tip_positions()[:, 2].min())
    out = []
    for v, cam in zip(views, cams, strict=True):
        frame = cam.read()
        truth = float(drv.ground_truth().force)
        out.append(ProbeSample(surface, pose, v, kind, setpoint, gap, truth,
                               float(est.estimate(frame).force)))
    return out


def format_summary(name: str, result: ProbeResult) -> str:
    """A few lines for people: the three figures, then per height and per force."""
    s = result.summary()
    lines = [
        f"{name} ({result.config.gripper}, {s['frames']} frames, contact at "
        f">= {result.config.contact_n:g} N): phantom rate {_pct(s['phantom_rate'])}, "
        f"miss rate {_pct(s['miss_rate'])}, force error {_pct(s['force_error'])}",
    ]
    for h, row in s["per_height"].items():
        lines.append(f"  air {float(h) * 1000:5.1f} mm: phantom {_pct(row['phantom_rate'])}, "
                     f"mean {row['mean_estimate_n']:.2f} N, max {row['max_estimate_n']:.2f} N")
    for f, row in s["per_force"].items():
        lines.append(f"  press {float(f):4.1f} N (true {row['mean_true_n']:.2f} N): estimate "
                     f"{row['mean_estimate_n']:.2f} N, miss {_pct(row['miss_rate'])}, "
                     f"error {_pct(row['force_error'])}")
    return "\n".join(lines)


def _pct(x: float) -> str:
    return "n/a" if math.isnan(x) else f"{100 * x:.1f}%"


def plot_probe(results: dict[str, ProbeResult], path: str) -> str:
    """Estimated force against height in the air and against true force, one line per name."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    top = 0.0
    for name, r in results.items():
        s = r.summary()
        hs = [float(h) * 1000 for h in s["per_height"]]
        a.plot(hs, [row["mean_estimate_n"] for row in s["per_height"].values()], "o-",
               label=f"{name} (mean)")
        a.plot(hs, [row["max_estimate_n"] for row in s["per_height"].values()], "x:",
               label=f"{name} (max)")
        tr = [row["mean_true_n"] for row in s["per_force"].values()]
        b.plot(tr, [row["mean_estimate_n"] for row in s["per_force"].values()], "o-", label=name)
        top = max([top, *tr])
    a.axhline(next(iter(results.values())).config.contact_n, color="k", ls="--", lw=0.8,
              label="contact threshold")
    a.set(xlabel="fingertip height above the surface (mm)", ylabel="estimated force (N)",
          title="in the air (true force 0 N)", xscale="log")
    heights = sorted(float(h) * 1000 for h in next(iter(results.values())).config.heights_m)
    a.set_xticks(heights, [f"{h:g}" for h in heights])
    a.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    b.plot([0, top], [0, top], "k--", lw=0.8, label="truth")
    b.set(xlabel="true force (N)", ylabel="estimated force (N)", title="pressed")
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
