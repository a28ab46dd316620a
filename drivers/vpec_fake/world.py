"""The scripted world behind the ``fake`` rig: a gripper above a table, 1 px = 1 mm.

It models a lift with a linear compliance (a table ``tip_length`` below the lift, ``stiffness``
N/m), base (x) and arm (y) position joints with speed limits, an optional base scale error
(odometry does not see it) and fingertip stick-slip, a lift effort limit that trips a fault,
two Gaussian fingertip pressure patches, and one flat object that a closing gripper can pinch:
a disc, or a bar that only fingertips closing across it can pinch (the wrist's yaw turns them).
Time advances only when the camera is read (lock-step, like the sim), so a run is the same
every time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vpec_skills.pressure import pixel_area_map
from vpec_skills.skills.align import fold
from vpec_skills.types import PressureImage

W, H = 160, 120
PX_PER_M = 1000.0
HOMOGRAPHY = np.array([[PX_PER_M, 0.0, 10.0], [0.0, PX_PER_M, 10.0], [0.0, 0.0, 1.0]])
AREA = pixel_area_map(HOMOGRAPHY, W, H)
ACROSS_TOLERANCE = 0.35
"""How far (rad) from across a bar the closing axis may be for the fingertips to pinch it."""
PA_PER_LEVEL = 500.0
"""Pressure (Pa) per green level when :attr:`FakeWorld.show_pressure` draws it (255 = 127.5 kPa,
about 14 N over the two patches)."""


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
    """The state of the scripted world (SI units: m, N, N/m, m/s, s); see the module doc.

    Attributes:
        rate: frames per second; each :meth:`step` is one frame period.
        stiffness: table stiffness under the fingertips (N/m).
        tip_length: lift height at which the fingertips meet the table (m).
        lift, base, arm, aperture: the joints' starting positions (m).
        lift_speed, lateral_speed, grip_speed: speed limits (m/s).
        lift_max_force: the lift's full-scale effort (N).
        base_scale: how far the base moves per metre commanded (odometry sees 1).
        friction: fingertip friction coefficient (0 = no stick-slip).
        lateral_stiffness: fingertip shear stiffness for stick-slip (N/m).
        object_xy: the pinchable object's surface position (m), or None for none.
        object_width: the object's width (m); the gripper cannot close past it while held.
        object_length: a bar's length (m; 0 = a disc); a bar is pinched only by fingertips
            closing within :data:`ACROSS_TOLERANCE` of across it.
        object_yaw: the bar's long axis (rad, surface frame).
        pinch_tolerance: how close the fingertips' midpoint must be to pinch it (m).
        wrist_yaw: the wrist's starting yaw (rad); the fingertips' closing axis lies at
            ``yaw_sense * wrist_yaw`` in the surface frame.
        yaw_sense: -1 for a surface frame in which a positive yaw turns the tips clockwise.
        yaw_speed: the wrist's speed limit (rad/s).
        runstop: whether the run-stop is engaged (the driver refuses commands).
        show_pressure: draw the true pressure into the camera image's green channel
            (:data:`PA_PER_LEVEL` Pa per level), so an estimator that sees only the frame (a
            served one, in another process) can recover it; off by default.
    """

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
    object_length: float = 0.0
    object_yaw: float = 0.0
    pinch_tolerance: float = 0.005
    wrist_yaw: float = 0.0
    yaw_sense: float = 1.0
    yaw_speed: float = 1.0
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
    runstop: bool = False
    show_pressure: bool = False

    def __post_init__(self) -> None:
        self.targets = {
            "lift": self.lift,
            "base": self.base,
            "arm": self.arm,
            "gripper": self.aperture,
            "wrist_yaw": self.wrist_yaw,
        }
        self.limits = {j: 1.0 for j in self.targets}
        self.odom = self.base

    def tip_z(self) -> float:
        """Fingertip height above the table (m); negative while pressing."""
        return self.lift - self.tip_length

    def force(self) -> float:
        """Normal force of the fingertips on the table (N)."""
        return max(0.0, -self.tip_z()) * self.stiffness

    def centre(self) -> tuple[float, float]:
        """Surface point midway between the tips, including any stick-slip lag."""
        return self.base + self.slip[0], self.arm + self.slip[1]

    def tips(self) -> list[tuple[float, float]]:
        """The two fingertips' surface points (m)."""
        cx, cy = self.centre()
        half = max(self.aperture, 0.0) / 2.0
        a = self.yaw_sense * self.wrist_yaw
        dx, dy = half * math.cos(a), half * math.sin(a)
        return [(cx - dx, cy - dy), (cx + dx, cy + dy)]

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
        self.wrist_yaw += float(np.clip(self.targets["wrist_yaw"] - self.wrist_yaw,
                                        -self.yaw_speed * dt, self.yaw_speed * dt))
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
            if closed and dist < self.pinch_tolerance and self._across():
                self.held = True
                self.aperture = self.object_width
        elif self.targets["gripper"] > self.object_width + 0.002:
            self.held = False
        if self.held:
            self.object_xy = self.centre()
            self.object_z = max(0.0, self.tip_z())
        else:
            self.object_z = 0.0

    def _across(self) -> bool:
        """Whether the fingertips close across the object (always, for a disc)."""
        if self.object_length <= 0:
            return True
        closing = self.yaw_sense * self.wrist_yaw
        return abs(fold(closing - self.object_yaw - math.pi / 2)) < ACROSS_TOLERANCE

    def object_mask(self) -> np.ndarray:
        """The object's pixels while it lies on the table: a disc of 7 px, or the bar."""
        if self.object_xy is None or self.object_z >= 0.005:
            return np.zeros((H, W), bool)
        vv, uu = np.indices((H, W))
        u, v = to_px(self.object_xy)
        if self.object_length <= 0:
            mask: np.ndarray = (uu - u) ** 2 + (vv - v) ** 2 <= 7**2
            return mask
        c, s = math.cos(self.object_yaw), math.sin(self.object_yaw)
        along = (uu - u) * c + (vv - v) * s
        across = -(uu - u) * s + (vv - v) * c
        bar: np.ndarray = ((np.abs(along) <= self.object_length * PX_PER_M / 2)
                           & (np.abs(across) <= self.object_width * PX_PER_M / 2))
        return bar

    def pressure(self, timestamp: float) -> PressureImage:
        """The true pressure now: half the force under each fingertip."""
        f = self.force()
        pts = [to_px(p) for p in self.tips()]
        return blob_image(pts, [f / 2, f / 2], timestamp)

    def image(self) -> np.ndarray:
        """The camera image: a grey table with the object in red while it lies there
        (and the pressure in green with :attr:`show_pressure`)."""
        img = np.full((H, W, 3), 90, np.uint8)
        img[self.object_mask()] = (200, 40, 40)
        if self.show_pressure:
            levels = np.rint(self.pressure(self.t).pressure / PA_PER_LEVEL)
            img[..., 1] = np.clip(levels, 0, 255).astype(np.uint8)
        return img
