"""A small scripted world for unit tests of filters, control and skills (not a plugin).

A gripper above a table, 1 px = 1 mm: lift with a linear compliance, base (x) and arm (y)
position joints with speed limits, an optional base scale error and fingertip stick-slip, two
Gaussian fingertip pressure patches, and one flat object that a closing gripper can pinch.
Time advances only when the camera is read (lock-step, like the sim).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vpec_skills.errors import EffortLimitError
from vpec_skills.interfaces import Camera, ObjectDetector, PressureEstimator, RobotDriver
from vpec_skills.pressure import pixel_area_map
from vpec_skills.skills.base import SkillContext
from vpec_skills.types import Detection, Frame, GroundTruth, Joint, PressureImage, RobotState

W, H = 160, 120
PX_PER_M = 1000.0
HOMOGRAPHY = np.array([[PX_PER_M, 0.0, 10.0], [0.0, PX_PER_M, 10.0], [0.0, 0.0, 1.0]])
AREA = pixel_area_map(HOMOGRAPHY, W, H)


def to_px(xy: tuple[float, float]) -> tuple[float, float]:
    """Surface metres -> pixels."""
    return xy[0] * PX_PER_M + 10.0, xy[1] * PX_PER_M + 10.0


def blob_image(
    points: list[tuple[float, float]],
    forces: list[float],
    timestamp: float = 0.0,
    sigma: float = 3.0,
    shape: tuple[int, int] = (H, W),
) -> PressureImage:
    """A pressure image with a Gaussian patch of the given force (N) at each pixel point."""
    v, u = np.indices(shape, dtype=np.float64)
    p = np.zeros(shape)
    for (pu, pv), f in zip(points, forces, strict=True):
        g = np.exp(-((u - pu) ** 2 + (v - pv) ** 2) / (2 * sigma**2))
        s = float((g * AREA[: shape[0], : shape[1]]).sum())
        if s > 0 and f > 0:
            p += g * f / s
    return PressureImage(p, HOMOGRAPHY, AREA[: shape[0], : shape[1]], timestamp, "fake")


@dataclass
class FakeWorld:
    """The state of the scripted world; see the module doc."""

    rate: float = 30.0
    stiffness: float = 400.0
    tip_length: float = 0.30
    lift: float = 0.33
    base: float = 0.040
    arm: float = 0.050
    aperture: float = 0.030
    lift_speed: float = 0.03
    lateral_speed: float = 0.03
    grip_speed: float = 0.05
    lift_max_force: float = 20.0
    base_scale: float = 1.0
    friction: float = 0.0
    lateral_stiffness: float = 125.0
    object_xy: tuple[float, float] | None = (0.080, 0.050)
    object_width: float = 0.015
    pinch_tolerance: float = 0.005
    t: float = 0.0
    step_count: int = 0
    targets: dict[str, float] = field(default_factory=dict)
    limits: dict[str, float] = field(default_factory=dict)
    faults: set[str] = field(default_factory=set)
    held: bool = False
    object_z: float = 0.0
    slip: tuple[float, float] = (0.0, 0.0)
    stops: int = 0
    freeze_time: bool = False
    odom: float = 0.0

    def __post_init__(self) -> None:
        self.targets = {
            "lift": self.lift,
            "base": self.base,
            "arm": self.arm,
            "gripper": self.aperture,
            "wrist_yaw": 0.0,
        }
        self.limits = {j: 1.0 for j in self.targets}
        self.odom = self.base

    def tip_z(self) -> float:
        return self.lift - self.tip_length

    def force(self) -> float:
        return max(0.0, -self.tip_z()) * self.stiffness

    def centre(self) -> tuple[float, float]:
        """Surface point midway between the tips, including any stick-slip lag."""
        return self.base + self.slip[0], self.arm + self.slip[1]

    def tips(self) -> list[tuple[float, float]]:
        cx, cy = self.centre()
        half = max(self.aperture, 0.0) / 2.0
        return [(cx - half, cy), (cx + half, cy)]

    def step(self) -> None:
        """Advance one frame period."""
        dt = 1.0 / self.rate
        if not self.freeze_time:
            self.t += dt
        self.step_count += 1
        for joint, speed in (("lift", self.lift_speed), ("gripper", self.grip_speed)):
            cur = self.lift if joint == "lift" else self.aperture
            tgt = self.targets[joint]
            if joint == "gripper" and self.held:
                tgt = max(tgt, self.object_width)
            new = cur + float(np.clip(tgt - cur, -speed * dt, speed * dt))
            if joint == "lift":
                self.lift = new
            else:
                self.aperture = new
        old_b, old_a = self.base, self.arm
        step_b = float(np.clip(self.targets["base"] - self.odom, -self.lateral_speed * dt,
                               self.lateral_speed * dt))
        self.odom += step_b
        self.base += step_b * self.base_scale
        self.arm += float(np.clip(self.targets["arm"] - self.arm, -self.lateral_speed * dt,
                                  self.lateral_speed * dt))
        self._stick_slip(self.base - old_b, self.arm - old_a)
        f = self.force()
        if f / self.lift_max_force > self.limits["lift"]:
            self.faults.add("lift:effort_limit")
            self.targets["lift"] = self.lift
        self._pinch(f)

    def _stick_slip(self, db: float, da: float) -> None:
        if self.friction <= 0 or self.force() <= 0:
            self.slip = (0.0, 0.0)
            return
        sx, sy = self.slip[0] - db, self.slip[1] - da
        limit = self.friction * self.force() / self.lateral_stiffness
        mag = math.hypot(sx, sy)
        if mag > limit:
            sx, sy = sx * limit / mag, sy * limit / mag
        self.slip = (sx, sy)

    def _pinch(self, f: float) -> None:
        if self.object_xy is None:
            return
        if not self.held:
            cx, cy = self.centre()
            dist = math.hypot(cx - self.object_xy[0], cy - self.object_xy[1])
            closed = self.aperture <= self.object_width + 1e-4 and f > 0.1
            if closed and dist < self.pinch_tolerance:
                self.held = True
                self.aperture = self.object_width
        elif self.targets["gripper"] > self.object_width + 0.002:
            self.held = False
        if self.held:
            self.object_xy = self.centre()
            self.object_z = max(0.0, self.tip_z())
        else:
            self.object_z = 0.0

    def pressure(self, timestamp: float) -> PressureImage:
        f = self.force()
        pts = [to_px(p) for p in self.tips()]
        return blob_image(pts, [f / 2, f / 2], timestamp)

    def image(self) -> np.ndarray:
        img = np.full((H, W, 3), 90, np.uint8)
        if self.object_xy is not None and self.object_z < 0.005:
            u, v = to_px(self.object_xy)
            vv, uu = np.indices((H, W))
            img[(uu - u) ** 2 + (vv - v) ** 2 <= 7**2] = (200, 40, 40)
        return img


class FakeDriver(RobotDriver):
    """Commands the :class:`FakeWorld`."""

    def __init__(self, world: FakeWorld, raise_on_fault: bool = False) -> None:
        self.world = world
        self.raise_on_fault = raise_on_fault
        self.commands: list[tuple[str, str, float]] = []

    def connect(self) -> None:
        pass

    def state(self) -> RobotState:
        w = self.world
        if self.raise_on_fault and w.faults:
            raise EffortLimitError("lift over its effort limit", frozenset(w.faults))
        moving = any(
            abs(w.targets[j] - v) > 1e-5
            for j, v in (("lift", w.lift), ("base", w.odom), ("arm", w.arm))
        )
        return RobotState(
            timestamp=w.t,
            positions={"lift": w.lift, "base": w.odom, "arm": w.arm, "gripper": w.aperture,
                       "wrist_yaw": 0.0},
            efforts={"lift": -w.force() / w.lift_max_force, "base": 0.0, "arm": 0.0,
                     "gripper": 0.0, "wrist_yaw": 0.0},
            faults=frozenset(w.faults),
            moving=moving,
        )

    def move_to(self, joint: Joint, value: float) -> None:
        self.commands.append(("move_to", joint, value))
        self.world.targets[joint] = value

    def move_by(self, joint: Joint, delta: float) -> None:
        self.commands.append(("move_by", joint, delta))
        self.world.targets[joint] += delta

    def stop(self) -> None:
        w = self.world
        w.stops += 1
        self.commands.append(("stop", "all", 0.0))
        w.targets.update(lift=w.lift, base=w.odom, arm=w.arm, gripper=w.aperture)

    def joint_limits(self) -> dict[str, tuple[float, float]]:
        return {"lift": (0.0, 1.1), "arm": (0.0, 0.52), "base": (-10.0, 10.0),
                "gripper": (0.0, 0.1), "wrist_yaw": (-1.4, 4.4)}

    def set_effort_limit(self, joint: Joint, fraction: float) -> None:
        self.world.limits[joint] = fraction

    def effort_limits(self) -> dict[str, float]:
        return dict(self.world.limits)

    def max_efforts(self) -> dict[str, float]:
        return {"lift": self.world.lift_max_force}

    def wait_until_idle(self, timeout: float) -> bool:
        return True

    def ground_truth(self) -> GroundTruth:
        w = self.world
        f = w.force()
        objects = {}
        if w.object_xy is not None:
            objects["penny"] = (w.object_xy[0], w.object_xy[1], w.object_z, 0.0)
        tips = np.array(w.tips()) if f > 0 else np.zeros((0, 2))
        return GroundTruth(
            timestamp=w.t, force=f, fingertips=tips,
            cop=w.centre() if f > 0 else None, objects=objects, held={"penny": w.held},
        )


class FakeCamera(Camera):
    """Each read advances the world one frame period and returns its image."""

    def __init__(self, world: FakeWorld, fail_after: int | None = None) -> None:
        self.world = world
        self.fail_after = fail_after
        self.reads = 0

    def read(self) -> Frame:
        self.reads += 1
        self.world.step()
        return Frame(self.world.image(), self.world.t, "fake", homography=HOMOGRAPHY)


class FakeEstimator(PressureEstimator):
    """Exact pressure of the world; ``drop`` = set of frame indices to fail."""

    def __init__(self, world: FakeWorld, drop: set[int] | None = None) -> None:
        self.world = world
        self.drop = drop or set()
        self.calls = 0

    def estimate(self, frame: Frame) -> PressureImage:
        self.calls += 1
        if self.calls in self.drop:
            raise RuntimeError("estimator hiccup")
        return self.world.pressure(frame.timestamp)


class FakeDetector(ObjectDetector):
    """Finds the world's object while it lies on the table."""

    def __init__(self, world: FakeWorld) -> None:
        self.world = world

    def detect(self, frame: Frame) -> list[Detection]:
        w = self.world
        if w.object_xy is None or w.object_z > 0.005:
            return []
        return [Detection("penny", to_px(w.object_xy), 1.0)]


def make_context(
    world: FakeWorld | None = None, drop: set[int] | None = None, detector: bool = True, **kw: float
) -> tuple[FakeWorld, FakeDriver, SkillContext]:
    """A world, its driver and a SkillContext over it (kw go to FakeWorld)."""
    w = world or FakeWorld(**kw)  # type: ignore[arg-type]
    d = FakeDriver(w)
    det = FakeDetector(w) if detector else None
    ctx = SkillContext(d, FakeCamera(w), FakeEstimator(w, drop), det)
    return w, d, ctx
