"""Ground truth: the pressure field on the surface, the total force, fingertip contacts, objects.

Pressure model (elastic foundation): MuJoCo gives each contact's normal force but no patch. For
every gripper geom touching the surface, points sampled densely on the geom's real surface are
placed in the world; each point below ``z_min + delta`` gets weight ``delta - (z - z_min)``,
the indentation of a thin compliant layer whose depth ``delta = delta0 + penetration + F / k``
grows with the contact's force. The weights are binned onto the sensor's taxel grid and scaled so
the geom's pressure integrates exactly to MuJoCo's normal force for it; a suction cup's concave
face gives a ring at light load that fills into an ellipse as the load rises or the cup tilts.
Force that falls outside the 185 x 105 grid is lost from the image, never re-scaled into it.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import cv2
import mujoco
import numpy as np

from vpec_sim.model import CUP_DEPTH, CUP_HALF_HEIGHT, CUP_RADIUS, ModelInfo
from vpec_sim.scene import SENSOR_COLS, SENSOR_PITCH, SENSOR_ROWS
from vpec_skills.types import GroundTruth, SensorFrame

SPACING = 0.0005
DELTA0 = 0.0003
WIDE_ORIGIN = (-0.25, -0.2)
"""Surface point (m) of the wide grid's (row 0, col 0) corner."""
WIDE_SHAPE = (400, 560)
"""Wide grid (rows, cols) at the taxel pitch: 0.7 x 0.5 m of table around the sensor."""
LAYER_K = {"tendon": 1500.0, "pneumatic": 300.0, "object": 20000.0}


class WorldView(Protocol):
    """What the ground truth reads of a world (:class:`vpec_sim.world.World` is one): the
    MuJoCo model and data, the model's names, the clock and the object poses."""

    info: ModelInfo

    @property
    def model(self) -> Any:
        """The MuJoCo model."""

    @property
    def data(self) -> Any:
        """The MuJoCo data."""

    @property
    def time(self) -> float:
        """The world's clock (s)."""

    @property
    def pressure_model(self) -> Any:
        """The ground-truth pressure model of this world (a :class:`PressureModel`)."""

    def object_pose(self, name: str) -> tuple[float, float, float, float]:
        """An object's pose: x, y, z (m) and yaw (rad)."""


def _disc(radius: float, spacing: float) -> np.ndarray:
    n = math.ceil(radius / spacing)
    g = np.arange(-n, n + 1) * spacing
    x, y = np.meshgrid(g, g)
    keep = x**2 + y**2 <= radius**2
    return np.stack([x[keep], y[keep]], axis=1)


def _ring(radius: float, z0: float, z1: float, spacing: float) -> np.ndarray:
    nphi = max(8, int(2 * math.pi * radius / spacing))
    nz = max(2, int((z1 - z0) / spacing) + 1)
    phi = np.linspace(0, 2 * math.pi, nphi, endpoint=False)
    zz = np.linspace(z0, z1, nz)
    P, Z = np.meshgrid(phi, zz)
    return np.stack([radius * np.cos(P).ravel(), radius * np.sin(P).ravel(), Z.ravel()], axis=1)


def cup_points(spacing: float = SPACING) -> np.ndarray:
    """Surface points of a suction cup (cylinder geom frame): a concave face and its side rim."""
    xy = _disc(CUP_RADIUS, spacing)
    rho2 = (xy**2).sum(axis=1) / CUP_RADIUS**2
    face = np.column_stack([xy, -CUP_HALF_HEIGHT + CUP_DEPTH * (1.0 - rho2)])
    rim = _ring(CUP_RADIUS, -CUP_HALF_HEIGHT, CUP_HALF_HEIGHT, spacing)
    return np.vstack([face, rim])


def primitive_points(gtype: int, size: np.ndarray, spacing: float = SPACING) -> np.ndarray:
    """Points on the surface of a MuJoCo primitive geom, in the geom frame."""
    if gtype == mujoco.mjtGeom.mjGEOM_SPHERE or gtype == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        r = float(size[0])
        n = max(50, int(4 * math.pi * r**2 / spacing**2))
        i = np.arange(n) + 0.5
        phi = np.arccos(1 - 2 * i / n)
        th = math.pi * (1 + 5**0.5) * i
        p = np.stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)], axis=1)
        scale = size[:3] if gtype == mujoco.mjtGeom.mjGEOM_ELLIPSOID else np.array([r, r, r])
        return np.asarray(p * scale, dtype=np.float64)
    if gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
        r, h = float(size[0]), float(size[1])
        side = _ring(r, -h, h, spacing)
        caps = primitive_points(mujoco.mjtGeom.mjGEOM_SPHERE, np.array([r, 0, 0]), spacing)
        caps[:, 2] += np.where(caps[:, 2] >= 0, h, -h)
        return np.vstack([side, caps])
    if gtype == mujoco.mjtGeom.mjGEOM_CYLINDER:
        r, h = float(size[0]), float(size[1])
        d = _disc(r, spacing)
        top = np.column_stack([d, np.full(len(d), h)])
        bot = np.column_stack([d, np.full(len(d), -h)])
        return np.vstack([top, bot, _ring(r, -h, h, spacing)])
    if gtype == mujoco.mjtGeom.mjGEOM_BOX:
        sx, sy, sz = (float(v) for v in size[:3])
        faces = []
        for ax, (a, b, c) in enumerate([(sy, sz, sx), (sx, sz, sy), (sx, sy, sz)]):
            ga = np.arange(-a, a + 1e-12, spacing)
            gb = np.arange(-b, b + 1e-12, spacing)
            A, B = np.meshgrid(ga, gb)
            for sgn in (-1, 1):
                pts = np.zeros((A.size, 3))
                other = [i for i in range(3) if i != ax]
                pts[:, other[0]] = A.ravel()
                pts[:, other[1]] = B.ravel()
                pts[:, ax] = sgn * c
                faces.append(pts)
        return np.vstack(faces)
    return np.zeros((1, 3))


class PressureModel:
    """Spreads contact normal forces into a surface pressure image (Pa) on the taxel grid."""

    def __init__(self, world: WorldView) -> None:
        m = world.model
        self.world = world
        self.rows, self.cols, self.pitch = SENSOR_ROWS, SENSOR_COLS, SENSOR_PITCH
        self.gripper_geoms = [m.geom(g).id for g in world.info.contact_geoms]
        self.surface_geoms = [m.geom(g).id for g in world.info.surface_geoms]
        self.object_geoms = [m.geom(g).id for gs in world.info.object_geoms.values() for g in gs]
        self._is_gripper = np.zeros(m.ngeom, bool)
        self._is_gripper[self.gripper_geoms] = True
        self._is_surface = np.zeros(m.ngeom, bool)
        self._is_surface[self.surface_geoms] = True
        self._is_object = np.zeros(m.ngeom, bool)
        self._is_object[self.object_geoms] = True
        self._surface_z = {}
        for g in self.surface_geoms:
            z = float(m.geom_pos[g][2])
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
                z += float(m.geom_size[g][2])
            self._surface_z[g] = z
        self._points: dict[int, np.ndarray] = {}
        self._body_frame: dict[int, int] = {}
        cup_names = set(world.info.tip_geoms) if world.info.gripper == "tendon" else set()
        for g in [*self.gripper_geoms, *self.object_geoms]:
            if m.geom(g).name in cup_names:
                # Mesh geoms are re-framed by MuJoCo; place the cup in its body frame instead.
                self._points[g] = cup_points() + m.geom_pos[g]
                self._body_frame[g] = int(m.geom_bodyid[g])
            else:
                self._points[g] = primitive_points(int(m.geom_type[g]), m.geom_size[g].copy())
        self._force6 = np.zeros(6)

    def contacts(
        self, include_objects: bool = False
    ) -> dict[int, tuple[float, float, int, list[np.ndarray]]]:
        """geom id -> (normal force N, max penetration m, surface geom, contact points) for every
        gripper (and optionally object) geom touching the surface."""
        m, d = self.world.model, self.world.data
        out: dict[int, tuple[float, float, int, list[np.ndarray]]] = {}
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if self._is_surface[g1]:
                g, s = g2, g1
            elif self._is_surface[g2]:
                g, s = g1, g2
            else:
                continue
            if not (self._is_gripper[g] or (include_objects and self._is_object[g])):
                continue
            mujoco.mj_contactForce(m, d, i, self._force6)
            fn = float(self._force6[0])
            if fn <= 0:
                continue
            f0, p0, s0, pts = out.get(g, (0.0, 0.0, s, []))
            pts.append(c.pos.copy())
            out[g] = (f0 + fn, max(p0, -float(c.dist)), s0, pts)
        return out

    def surface_top(self, surface: int) -> float:
        """Height (m) of a surface geom's top face."""
        return self._surface_z[surface]

    def geom_patches(
        self, contacts: dict[int, tuple[float, float, int, list[np.ndarray]]]
    ) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Each touching geom's patch: geom id -> (surface points (N, 2) m, force per point
        (N,) N). The patch is the geom's part within a force-dependent layer of the surface."""
        d = self.world.data
        out: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        kind = self.world.info.gripper
        for g, (fn, pen, s, _pts) in contacts.items():
            b = self._body_frame.get(g)
            if b is None:
                P = self._points[g] @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
            else:
                P = self._points[g] @ d.xmat[b].reshape(3, 3).T + d.xpos[b]
            z = P[:, 2] - self._surface_z[s]
            zmin = float(z.min())
            k = LAYER_K["object"] if self._is_object[g] else LAYER_K[kind]
            delta = DELTA0 + max(pen, 0.0) + fn / k
            w = delta - (z - zmin)
            keep = w > 0
            if not np.any(keep):
                continue
            w = w[keep]
            out[g] = (P[keep, :2], w * (fn / float(w.sum())))
        return out

    def patches(
        self, contacts: dict[int, tuple[float, float, int, list[np.ndarray]]]
    ) -> tuple[list[tuple[np.ndarray, np.ndarray]], dict[int, np.ndarray]]:
        """Each touching geom's patch as (surface points (N, 2) m, force per point (N,) N), and
        the patch centroids (x, y)."""
        per = self.geom_patches(contacts)
        centroids = {
            g: (xy * f[:, None]).sum(axis=0) / float(f.sum()) for g, (xy, f) in per.items()
        }
        return list(per.values()), centroids

    def rasterize(
        self,
        patches: list[tuple[np.ndarray, np.ndarray]],
        origin: tuple[float, float] = (0.0, 0.0),
        shape: tuple[int, int] | None = None,
    ) -> np.ndarray:
        """Pressure (Pa) on a grid of ``shape`` (rows, cols) at the taxel pitch whose (0, 0)
        corner is at surface point ``origin``; force outside the grid is dropped."""
        rows, cols = shape or (self.rows, self.cols)
        grid = np.zeros(rows * cols)
        for xy, f in patches:
            col = np.floor((xy[:, 0] - origin[0]) / self.pitch).astype(np.int64)
            row = np.floor((xy[:, 1] - origin[1]) / self.pitch).astype(np.int64)
            inside = (col >= 0) & (col < cols) & (row >= 0) & (row < rows)
            if np.any(inside):
                idx = row[inside] * cols + col[inside]
                grid += np.bincount(idx, weights=f[inside] / self.pitch**2, minlength=grid.size)
        img = grid.reshape(rows, cols)
        nz_r = np.flatnonzero(img.any(axis=1))
        if nz_r.size:
            nz_c = np.flatnonzero(img.any(axis=0))
            r0, r1 = max(0, nz_r[0] - 3), min(rows, nz_r[-1] + 4)
            c0, c1 = max(0, nz_c[0] - 3), min(cols, nz_c[-1] + 4)
            win = img[r0:r1, c0:c1]
            total = win.sum()
            blurred = np.asarray(
                cv2.GaussianBlur(win, (5, 5), 0.7, borderType=cv2.BORDER_CONSTANT), np.float64
            )
            s = blurred.sum()
            if s > 0:
                img[r0:r1, c0:c1] = blurred * (total / s)
        return img

    def field(
        self, contacts: dict[int, tuple[float, float, int, list[np.ndarray]]]
    ) -> tuple[np.ndarray, dict[int, np.ndarray]]:
        """Pressure image (Pa) on the sensor grid and each geom's patch centroid (x, y)."""
        patches, centroids = self.patches(contacts)
        return self.rasterize(patches), centroids


def compute_ground_truth(
    world: WorldView, wide: bool = False
) -> tuple[GroundTruth, np.ndarray | None]:
    """The world's :class:`GroundTruth` now, and (if ``wide``) the pressure on the wide grid
    (:data:`WIDE_ORIGIN`, :data:`WIDE_SHAPE`) that covers the table around the sensor."""
    pm: PressureModel = world.pressure_model
    contacts = pm.contacts()
    patches, centroids = pm.patches(contacts)
    img = pm.rasterize(patches)
    wide_img = pm.rasterize(patches, WIDE_ORIGIN, WIDE_SHAPE) if wide else None
    force = float(sum(v[0] for v in contacts.values()))
    t = world.time
    tips = []
    m = world.model
    tip_ids = [m.geom(g).id for g in world.info.tip_geoms]
    if world.info.gripper == "tendon":
        for g in tip_ids:
            if g in centroids:
                tips.append(centroids[g])
    else:
        for side in ("r", "l"):
            ids = [g for g in centroids if m.geom(g).name.startswith(f"{side}_")]
            if ids:
                wts = np.array([contacts[g][0] for g in ids])
                pts = np.array([centroids[g] for g in ids])
                tips.append((pts * wts[:, None]).sum(axis=0) / wts.sum())
    cop = None
    if force > 0 and centroids:
        wts = np.array([contacts[g][0] for g in centroids])
        pts = np.array(list(centroids.values()))
        c = (pts * wts[:, None]).sum(axis=0) / wts.sum()
        cop = (float(c[0]), float(c[1]))
    objects = {name: world.object_pose(name) for name in world.info.object_bodies}
    held = held_objects(world)
    gt = GroundTruth(
        timestamp=t,
        force=force,
        pressure=SensorFrame(img, SENSOR_PITCH, t),
        fingertips=np.array(tips, dtype=np.float64).reshape(-1, 2),
        cop=cop,
        objects=objects,
        held=held,
    )
    return gt, wide_img


def held_objects(world: WorldView) -> dict[str, bool]:
    """Object -> whether it is off the surface and touching the gripper."""
    m, d = world.model, world.data
    pm: PressureModel = world.pressure_model
    touching_grip: set[int] = set()
    touching_surface: set[int] = set()
    for i in range(d.ncon):
        c = d.contact[i]
        g1, g2 = int(c.geom1), int(c.geom2)
        for a, b in ((g1, g2), (g2, g1)):
            if pm._is_object[a]:
                if pm._is_gripper[b] or m.geom_contype[b] == 2:
                    touching_grip.add(a)
                if pm._is_surface[b]:
                    touching_surface.add(a)
    out = {}
    for name, geoms in world.info.object_geoms.items():
        ids = {m.geom(g).id for g in geoms}
        z = world.object_pose(name)[2]
        lifted = z > world.info.object_rest_z[name] + 0.003
        out[name] = bool(lifted and ids & touching_grip and not ids & touching_surface)
    return out


def sensor_pressure(world: WorldView) -> np.ndarray:
    """What a real sensor would read: every contact on the sensor (gripper and objects), Pa."""
    pm: PressureModel = world.pressure_model
    contacts = pm.contacts(include_objects=True)
    sensor = world.info.sensor_geom
    if sensor is not None:
        sid = world.model.geom(sensor).id
        contacts = {g: v for g, v in contacts.items() if v[2] == sid}
    img, _ = pm.field(contacts)
    return img
