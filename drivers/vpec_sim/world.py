"""The lock-step simulated world: a MuJoCo model of a scene, stepped at a control rate, with
Stretch-like joint controllers (speed, acceleration and effort limits, guarded-contact faults)
and switchable imperfections (carpet slip, stick-slip fingertip friction, backlash).

Time advances only when asked (:meth:`World.step_tick`, :meth:`World.advance_to`), never with
the wall clock, so a run is deterministic for a seed.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from vpec_sim.model import (
    ARM_MAX,
    FOOT_HALF_HEIGHT,
    FOOT_HIDDEN_Z,
    FOOT_MARGIN,
    LIFT_MAX,
    LIP_FLARE,
    LIP_FLARE_MAX_N,
    LIP_FLARE_REF_N,
    LIP_SWELL,
    PNEU_K,
    PNEU_LINKS,
    PNEU_MAX_TORQUE,
    PNEU_RADIUS,
    TENDON_MAX_TORQUE,
    ModelInfo,
    build_mjcf,
    pneumatic_aperture,
    pneumatic_rest,
    tendon_aperture,
)
from vpec_sim.scene import Scene, load_scene
from vpec_skills.errors import InvalidInputError

EFFORT_TAU = 0.03
"""Time constant (s) of the effort filter that guarded contacts watch."""


@dataclass
class JointSpec:
    """Limits of one commanded joint: position range, default and maximum speed, acceleration,
    maximum effort (N or N m), the effort fraction that trips a fault, and backlash."""

    lo: float
    hi: float
    speed: float
    max_speed: float
    accel: float
    max_effort: float
    effort_limit: float
    backlash: float = 0.0


JOINT_SPECS: dict[str, JointSpec] = {
    "lift": JointSpec(0.0, LIFT_MAX, 0.11, 0.15, 0.6, 45.0, 0.6, 0.0008),
    "arm": JointSpec(0.0, ARM_MAX, 0.15, 0.4, 0.6, 40.0, 0.6, 0.0012),
    "base": JointSpec(-5.0, 5.0, 0.05, 0.1, 0.3, 150.0, 0.6),
    "wrist_yaw": JointSpec(-1.75, 4.0, 1.0, 3.0, 4.0, 1.5, 0.8, 0.01),
    "gripper": JointSpec(-0.03, 0.1, 0.08, 0.2, 0.6, TENDON_MAX_TORQUE, 0.9),
}
"""Stretch-like defaults (m, m/s, rad, N; the gripper in metres of aperture)."""


@dataclass
class _Axis:
    """Motion profile of one joint: motor position, velocity and goal, with backlash output."""

    spec: JointSpec
    motor: float
    goal: float
    vel: float = 0.0
    speed: float = 0.0
    out: float = 0.0
    effort: float = 0.0
    limit: float = 1.0
    backlash: float = 0.0
    faulted: bool = False

    def step(self, dt: float) -> None:
        dist = self.goal - self.motor
        vmax = min(self.speed, math.sqrt(2.0 * self.spec.accel * abs(dist)))
        want = math.copysign(vmax, dist)
        dv = self.spec.accel * dt
        self.vel += min(max(want - self.vel, -dv), dv)
        nxt = self.motor + self.vel * dt
        if (self.goal - nxt) * dist <= 0.0 and abs(self.vel) <= 2 * dv:
            nxt, self.vel = self.goal, 0.0
        self.motor = nxt
        half = self.backlash / 2.0
        if self.motor - self.out > half:
            self.out = self.motor - half
        elif self.out - self.motor > half:
            self.out = self.motor + half

    @property
    def moving(self) -> bool:
        return self.vel != 0.0 or self.motor != self.goal


@dataclass
class _BaseMove:
    """Carpet slip of the current base move: true displacement = (1 + scale) * odometry plus
    noise and sideways drift growing along the move."""

    start_odom: float = 0.0
    start_xy: tuple[float, float] = (0.0, 0.0)
    total: float = 0.0
    scale: float = 0.0
    noise: float = 0.0
    lateral: float = 0.0


@dataclass
class _TipFriction:
    stuck: bool = True
    last_xy: tuple[float, float] = (0.0, 0.0)


def _table(fn: Any, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    xs = np.linspace(lo, hi, 801)
    ys = np.array([fn(x) for x in xs])
    order = np.argsort(ys)
    return ys[order], xs[order]


_TENDON_AP, _TENDON_TH = _table(tendon_aperture, -0.6, 0.6)
_PNEU_AP, _PNEU_P = _table(pneumatic_aperture, -0.45, 1.0)


class World:
    """A simulated scene: model, data, joint controllers, imperfections and the clock.

    Args:
        scene: a :class:`Scene`, preset name, YAML path or dict.
        seed: seeds every random imperfection (carpet slip noise).
        control_rate: control ticks per second (commands and frames happen on ticks).
        overrides: top-level scene keys to replace (e.g. ``gripper="pneumatic"``).
    """

    def __init__(
        self,
        scene: Scene | str | Path | dict[str, Any] | None = None,
        seed: int | None = None,
        control_rate: float | None = None,
        **overrides: Any,
    ) -> None:
        sc = load_scene(scene)
        if control_rate is not None:
            overrides["control_rate"] = control_rate
        if seed is not None:
            overrides["seed"] = seed
        if overrides:
            sc = sc.with_overrides(**overrides)
        self.scene: Scene = sc
        xml, info = build_mjcf(sc)
        self.xml = xml
        self.info: ModelInfo = info
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        self.control_rate = float(sc.control_rate)
        self.n_sub = max(1, round(1.0 / (sc.control_rate * sc.timestep)))
        self.dt = 1.0 / (self.control_rate * self.n_sub)
        self.tick = 0
        self._gt_cache: Any = None
        self._pressure: Any = None
        self.keep_history = False
        self.history: dict[int, Any] = {}
        self.realtime = False
        self._wall0: float | None = None
        self.substep_hooks: list[Callable[[float], None]] = []
        self._ids()
        self.reset(sc.seed)

    def _ids(self) -> None:
        m = self.model
        self._act = {
            n: m.actuator(n).id
            for n in ("lift", "arm", "wrist_yaw", "base_x", "base_y", "base_yaw")
        }
        self._grip_act = (
            [m.actuator("gripper_r").id, m.actuator("gripper_l").id]
            if self.info.gripper == "tendon"
            else [m.actuator("gripper").id]
        )
        self._qadr = {
            n: int(m.joint(n).qposadr[0])
            for n in ("lift", "arm", "wrist_yaw", "base_x", "base_y", "base_yaw")
        }
        self._vadr = {
            n: int(m.joint(n).dofadr[0])
            for n in ("lift", "arm", "wrist_yaw", "base_x", "base_y", "base_yaw")
        }
        self._pair_ids = [
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_PAIR, p) for p in self.info.tip_pairs
        ]
        self._pair_geom = [int(m.pair_geom1[p]) for p in self._pair_ids]
        self._contact_geom_ids = {m.geom(g).id for g in self.info.contact_geoms}
        self._surface_geom_ids = {m.geom(g).id for g in self.info.surface_geoms}
        self._tip_site = [m.site(f"{s}_tip_site").id for s in ("r", "l")]
        self._palm = int(m.body("palm").id)
        self._lips: list[tuple[int, int, np.ndarray, float]] = []
        self._ribs: list[tuple[int, np.ndarray]] = []
        for g in range(m.ngeom):
            name = m.geom(g).name
            if name.endswith("_lip"):
                cup = int(m.geom(name.replace("_lip", "_cup")).id)
                self._lips.append((cup, g, m.geom_size[g].copy(), float(m.geom_pos[g, 2])))
            elif "_rib" in name:
                self._ribs.append((g, m.geom_size[g].copy()))
        self._feet = [
            (int(m.geom(seg).id), int(m.geom(foot).id))
            for seg, foot in self.info.foot_geoms.items()
        ]
        self._stick_slip = bool(self.scene.imperfections.stick_slip)
        if self.info.gripper == "tendon":
            self._close_q = [int(m.joint(f"{s}_close").qposadr[0]) for s in ("r", "l")]

    # ----------------------------------------------------------------- set-up
    def reset(self, seed: int | None = None) -> None:
        """Back to the scene's initial state (time 0), reseeding the imperfections."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self.rng = np.random.default_rng(self.scene.seed if seed is None else seed)
        self.tick = 0
        imp = self.scene.imperfections
        start = self.info.start
        for j in ("lift", "arm", "wrist_yaw"):
            d.qpos[self._qadr[j]] = start[j]
        self.axes: dict[str, _Axis] = {}
        for name, spec in JOINT_SPECS.items():
            s = JointSpec(**spec.__dict__)
            if name == "gripper" and self.info.gripper == "pneumatic":
                s.max_effort = 1.0
                s.lo = pneumatic_aperture(1.0)
                s.hi = pneumatic_aperture(-0.45)
            elif name == "gripper":
                s.lo = max(-0.03, tendon_aperture(0.55))
                s.hi = min(0.12, tendon_aperture(-0.55))
            pos = {
                "lift": start["lift"],
                "arm": start["arm"],
                "wrist_yaw": start["wrist_yaw"],
                "base": 0.0,
                "gripper": float(np.clip(self.scene.robot.gripper, s.lo, s.hi)),
            }[name]
            bl = 0.0
            if imp.backlash:
                bl = {
                    "lift": imp.backlash_lift,
                    "arm": imp.backlash_arm,
                    "wrist_yaw": imp.backlash_wrist_yaw,
                }.get(name, 0.0)
            self.axes[name] = _Axis(
                s, pos, pos, speed=s.speed, out=pos, limit=s.effort_limit, backlash=bl
            )
        self._base_move = _BaseMove()
        self._base_true = np.zeros(2)
        self.faults: set[str] = set()
        self.runstop = False
        grip = self.axes["gripper"].motor
        if self.info.gripper == "tendon":
            th = self._tendon_theta(grip)
            for q in self._close_q:
                d.qpos[q] = th
        else:
            tau = self._pneu_pressure(grip) * PNEU_MAX_TORQUE
            for side in ("r", "l"):
                for i in range(PNEU_LINKS):
                    d.qpos[m.joint(f"{side}_bend{i}").qposadr[0]] = pneumatic_rest(i) + tau / PNEU_K
        self._apply_ctrl()
        mujoco.mj_forward(m, d)
        self._tips = [
            _TipFriction(True, (float(d.site_xpos[s][0]), float(d.site_xpos[s][1])))
            for s in self._tip_site
        ]
        self._axis_list = list(self.axes.values())
        self._set_friction()
        self._gt_cache = None
        self.history = {}
        self._wall0 = None
        # Let the fingers and objects settle without advancing the clock's tick count.
        for _ in range(int(0.3 / self.dt)):
            self._physics_step(advance_profiles=False)
        d.time = 0.0
        self._visuals_stale = True

    @staticmethod
    def _tendon_theta(aperture: float) -> float:
        return float(np.interp(aperture, _TENDON_AP, _TENDON_TH))

    @staticmethod
    def _pneu_pressure(aperture: float) -> float:
        return float(np.interp(aperture, _PNEU_AP, _PNEU_P))

    # ----------------------------------------------------------------- clock
    @property
    def time(self) -> float:
        """Simulated time (s), exactly ``tick / control_rate``."""
        return self.tick / self.control_rate

    def step_tick(self, on_substep: Callable[[int], None] | None = None) -> None:
        """Advance one control tick (``n_sub`` physics steps); ``on_substep(i)`` runs after each."""
        for i in range(self.n_sub):
            self._physics_step(advance_profiles=True)
            if self.substep_hooks:
                t = (self.tick + (i + 1) / self.n_sub) / self.control_rate
                for hook in self.substep_hooks:
                    hook(t)
            if on_substep is not None:
                on_substep(i)
        self.tick += 1
        self._gt_cache = None
        if self.realtime:
            self._pace()

    def _pace(self) -> None:
        """Real-time mode only: sleep until the wall clock catches up with simulated time."""
        import time as _time

        now = _time.monotonic()
        if self._wall0 is None:
            self._wall0 = now - self.time
        lag = self.time - (now - self._wall0)
        if lag > 0:
            _time.sleep(lag)

    def update_visuals(self) -> None:
        """Bring the visual-only deformation cues up to the physics state, for a render.

        Cameras call it just before they draw, so the cues cost nothing on ticks no camera
        sees, and they are drawn where the rest of the scene is: the geoms' world poses are
        written with their sizes, not left to the next physics step. A no-op when nothing
        moved since the last call.
        """
        if self._visuals_stale:
            self._update_visuals()
            self._visuals_stale = False

    def _update_visuals(self) -> None:
        """Visual-only deformation cues: the rubber cup lips flare out and swell under load
        (the camera's only sight of how hard a stiff tendon finger presses); the pneumatic
        fingers' bellows swell with inflation, and each pneumatic segment pressed on a surface
        shows a flattened footprint over its contact patch (collision geometry is unchanged)."""
        m, d = self.model, self.data
        if self.info.gripper == "tendon":
            forces = self.pressure_model.contacts()
            for cup, lip, size0, z0 in self._lips:
                f = min(max(forces.get(cup, (0.0,))[0], 0.0), LIP_FLARE_MAX_N)
                load = math.sqrt(f / LIP_FLARE_REF_N)
                m.geom_size[lip, 0] = size0[0] + LIP_FLARE * load
                m.geom_size[lip, 1] = size0[1] + LIP_SWELL * load
                m.geom_pos[lip, 2] = z0 + LIP_SWELL * load
                body = m.geom_bodyid[lip]
                d.geom_xpos[lip] = d.xpos[body] + d.xmat[body].reshape(3, 3) @ m.geom_pos[lip]
        else:
            p = max(0.0, float(self.data.ctrl[self._grip_act[0]]))
            for rib, size0 in self._ribs:
                m.geom_size[rib, 0] = size0[0] * (1.0 + 0.4 * p)
                m.geom_size[rib, 1] = size0[1] * (1.0 + 0.15 * p)
            self._update_feet()

    def _update_feet(self) -> None:
        """Place each pneumatic segment's squash footprint over its ground-truth contact patch:
        an ellipse with the patch's centre, orientation and extent (twice its standard
        deviations, as for a filled disc) plus :data:`FOOT_MARGIN`, lying on the surface."""
        m, d = self.model, self.data
        pm = self.pressure_model
        contacts = pm.contacts()
        patches = pm.geom_patches(contacts)
        for seg, foot in self._feet:
            patch = patches.get(seg)
            if patch is None:
                m.geom_size[foot] = 1e-5
                m.geom_pos[foot] = d.geom_xpos[foot] = (0.0, 0.0, FOOT_HIDDEN_Z)
                continue
            xy, f = patch
            w = f / float(f.sum())
            c = w @ xy
            dev = xy - c
            evals, evecs = np.linalg.eigh((dev * w[:, None]).T @ dev)
            semi = 2.0 * np.sqrt(np.maximum(evals, 0.0)) + FOOT_MARGIN
            yaw = math.atan2(evecs[1, 1], evecs[0, 1])
            m.geom_size[foot] = (semi[1], semi[0], FOOT_HALF_HEIGHT)
            m.geom_pos[foot] = d.geom_xpos[foot] = (c[0], c[1], pm.surface_top(contacts[seg][2]))
            m.geom_quat[foot] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
            mujoco.mju_quat2Mat(d.geom_xmat[foot], m.geom_quat[foot])

    def remember(self) -> None:
        """Keep this tick's ground truth (sensor and wide grids) for an estimator that will ask
        for it later; cameras call it for every frame when an oracle is attached."""
        if self.keep_history and self.tick not in self.history:
            self.history[self.tick] = (self.ground_truth(), self.wide_pressure())
            for old in [t for t in self.history if t < self.tick - 15]:
                del self.history[old]

    def advance_to_tick(self, k: int) -> None:
        """Step until the clock reads tick ``k`` (no-op if already there or past)."""
        while self.tick < k:
            self.step_tick()

    def advance_to(self, t: float) -> None:
        """Step until simulated time reaches ``t`` (rounded up to a tick)."""
        self.advance_to_tick(math.ceil(t * self.control_rate - 1e-9))

    def advance(self, dt: float) -> None:
        """Step ``dt`` seconds of simulated time (rounded to ticks, at least one if dt > 0)."""
        n = round(dt * self.control_rate)
        self.advance_to_tick(self.tick + (max(1, n) if dt > 0 else 0))

    # ----------------------------------------------------------------- control
    def _apply_ctrl(self) -> None:
        d = self.data
        ax = self.axes
        d.ctrl[self._act["lift"]] = ax["lift"].out
        d.ctrl[self._act["arm"]] = ax["arm"].out
        d.ctrl[self._act["wrist_yaw"]] = ax["wrist_yaw"].out
        g = ax["gripper"].out
        u = self._tendon_theta(g) if self.info.gripper == "tendon" else self._pneu_pressure(g)
        for a in self._grip_act:
            d.ctrl[a] = u
        bm = self._base_move
        odo = ax["base"].motor - bm.start_odom
        frac = odo / bm.total if abs(bm.total) > 1e-9 else 0.0
        along = odo * (1.0 + bm.scale) + bm.noise * frac
        side = bm.lateral * frac
        yaw = float(d.qpos[self._qadr["base_yaw"]])
        c, s = math.cos(yaw), math.sin(yaw)
        x = bm.start_xy[0] + c * along - s * side
        y = bm.start_xy[1] + s * along + c * side
        self._base_true = np.array([x, y])
        d.ctrl[self._act["base_x"]] = x
        d.ctrl[self._act["base_y"]] = y
        d.ctrl[self._act["base_yaw"]] = 0.0

    def _raw_efforts(self) -> dict[str, float]:
        d = self.data
        f = d.actuator_force
        ax = self.axes
        act = self._act
        out = {
            "lift": float(f[act["lift"]]) / ax["lift"].spec.max_effort,
            "arm": float(f[act["arm"]]) / ax["arm"].spec.max_effort,
            "wrist_yaw": float(f[act["wrist_yaw"]]) / ax["wrist_yaw"].spec.max_effort,
        }
        bx, by = float(f[act["base_x"]]), float(f[act["base_y"]])
        yaw = float(d.qpos[self._qadr["base_yaw"]])
        out["base"] = (math.cos(yaw) * bx + math.sin(yaw) * by) / ax["base"].spec.max_effort
        g = self._grip_act
        if self.info.gripper == "tendon":
            out["gripper"] = -0.5 * (float(f[g[0]]) + float(f[g[1]])) / TENDON_MAX_TORQUE
        else:
            out["gripper"] = float(d.ctrl[g[0]]) - self._pneu_pressure(self.aperture())
        return out

    def _physics_step(self, advance_profiles: bool) -> None:
        if advance_profiles:
            dt = self.dt
            for ax in self._axis_list:
                if ax.vel != 0.0 or ax.motor != ax.goal:
                    ax.step(dt)
            self._apply_ctrl()
        mujoco.mj_step(self.model, self.data)
        self._visuals_stale = True
        if self._stick_slip:
            self._update_friction()
        raw = self._raw_efforts()
        a = self.dt / EFFORT_TAU
        for name, ax in self.axes.items():
            ax.effort += (raw[name] - ax.effort) * a
            if advance_profiles and not ax.faulted and abs(ax.effort) > min(ax.limit, 0.999):
                ax.faulted = True
                self.faults.add(f"{name}:effort_limit")
                self._halt(name)

    def _halt(self, name: str) -> None:
        """Guarded stop: hold the joint where it actually is, so the force stops growing."""
        ax = self.axes[name]
        if name in ("lift", "arm", "wrist_yaw"):
            q = float(self.data.qpos[self._qadr[name]])
            ax.motor += q - ax.out
            ax.out = q
        ax.goal = ax.motor
        ax.vel = 0.0

    def _set_friction(self) -> None:
        imp = self.scene.imperfections
        for i, pid in enumerate(self._pair_ids):
            tip = self._tip_of_pair(i)
            if imp.stick_slip:
                mu = imp.static_friction if self._tips[tip].stuck else imp.kinetic_friction
            else:
                mu = 0.5 * (imp.static_friction + imp.kinetic_friction)
            self.model.pair_friction[pid, 0] = mu
            self.model.pair_friction[pid, 1] = mu

    def _tip_of_pair(self, i: int) -> int:
        name = self.model.geom(self._pair_geom[i]).name
        return 0 if name.startswith("r_") else 1

    def _update_friction(self) -> None:
        imp = self.scene.imperfections
        changed = False
        xpos = self.data.site_xpos
        inv_dt = 1.0 / self.dt
        for k, s in enumerate(self._tip_site):
            x, y = float(xpos[s, 0]), float(xpos[s, 1])
            tf = self._tips[k]
            speed = math.hypot(x - tf.last_xy[0], y - tf.last_xy[1]) * inv_dt
            tf.last_xy = (x, y)
            if tf.stuck and speed > imp.slip_speed:
                tf.stuck, changed = False, True
            elif not tf.stuck and speed < 0.5 * imp.slip_speed:
                tf.stuck, changed = True, True
        if changed:
            self._set_friction()

    # ----------------------------------------------------------------- commands
    def command(self, joint: str, goal: float) -> None:
        """Move ``joint``'s motor toward ``goal`` (clipped to its limits); clears its fault."""
        if not math.isfinite(goal):
            raise InvalidInputError(f"{joint}: target must be finite, got {goal}")
        ax = self.axes[joint]
        ax.faulted = False
        self.faults.discard(f"{joint}:effort_limit")
        ax.effort = 0.0 if abs(ax.effort) > ax.limit else ax.effort
        goal = float(np.clip(goal, ax.spec.lo, ax.spec.hi))
        if joint == "base":
            self._start_base_move(goal)
        ax.goal = goal

    def _start_base_move(self, goal: float) -> None:
        imp = self.scene.imperfections
        ax = self.axes["base"]
        total = goal - ax.motor
        bm = self._base_move
        odo = ax.motor - bm.start_odom
        frac = odo / bm.total if abs(bm.total) > 1e-9 else 0.0
        along = odo * (1.0 + bm.scale) + bm.noise * frac
        side = bm.lateral * frac
        yaw = float(self.data.qpos[self._qadr["base_yaw"]])
        c, s = math.cos(yaw), math.sin(yaw)
        start = (bm.start_xy[0] + c * along - s * side, bm.start_xy[1] + s * along + c * side)
        if imp.carpet and abs(total) > 1e-6:
            # Additive noise and drift grow like a random walk with the move's length
            # (full sigma at 5 cm), so many small steps are not each as noisy as a long move.
            walk = min(1.0, math.sqrt(abs(total) / 0.05))
            new = _BaseMove(
                ax.motor,
                start,
                total,
                float(self.rng.normal(0.0, imp.carpet_scale_sigma)),
                float(self.rng.normal(0.0, imp.carpet_noise_sigma)) * walk,
                float(self.rng.normal(0.0, imp.carpet_lateral_sigma)) * walk,
            )
        else:
            new = _BaseMove(ax.motor, start, total)
        self._base_move = new

    def set_speed(self, joint: str, speed: float) -> None:
        """Set ``joint``'s cruise speed (clipped to its maximum)."""
        ax = self.axes[joint]
        if not (speed > 0 and math.isfinite(speed)):
            raise InvalidInputError(f"{joint}: speed must be positive, got {speed}")
        ax.speed = min(speed, ax.spec.max_speed)

    def stop(self, joint: str | None = None) -> None:
        """Stop ``joint`` (or every joint) where its motor is now, decelerating instantly."""
        for name, ax in self.axes.items():
            if joint is None or name == joint:
                ax.goal = ax.motor
                ax.vel = 0.0
                if name == "base":
                    self._start_base_move(ax.motor)

    # ----------------------------------------------------------------- state
    def aperture(self) -> float:
        """Gripper aperture (m): from the tendon's angle (tendon) or the tip gap (pneumatic)."""
        d = self.data
        if self.info.gripper == "tendon":
            th = 0.5 * sum(float(d.qpos[q]) for q in self._close_q)
            return tendon_aperture(th)
        R = d.xmat[self._palm]
        a, b = (d.site_xpos[s] for s in self._tip_site)
        gap = abs(float((a[0] - b[0]) * R[0] + (a[1] - b[1]) * R[3] + (a[2] - b[2]) * R[6]))
        return gap - 2 * PNEU_RADIUS * 0.85

    def positions(self) -> dict[str, float]:
        """Joint positions as the robot's own encoders report them (motor side, odometry)."""
        d = self.data
        ax = self.axes
        out = {}
        for j in ("lift", "arm", "wrist_yaw"):
            out[j] = float(d.qpos[self._qadr[j]]) + (ax[j].motor - ax[j].out)
        bx = float(d.qpos[self._qadr["base_x"]]) - float(d.ctrl[self._act["base_x"]])
        by = float(d.qpos[self._qadr["base_y"]]) - float(d.ctrl[self._act["base_y"]])
        yaw = float(d.qpos[self._qadr["base_yaw"]])
        out["base"] = ax["base"].motor + math.cos(yaw) * bx + math.sin(yaw) * by
        out["gripper"] = self.aperture()
        return out

    def efforts(self) -> dict[str, float]:
        """Filtered efforts as signed fractions of each joint's maximum."""
        return {n: float(a.effort) for n, a in self.axes.items()}

    @property
    def moving(self) -> bool:
        """Whether any joint's motion profile is still running."""
        return any(a.moving for a in self.axes.values())

    def base_pose(self) -> tuple[float, float, float]:
        """True base pose (x, y, yaw) offset from its start (m, rad), slip included."""
        d = self.data
        return (
            float(d.qpos[self._qadr["base_x"]]),
            float(d.qpos[self._qadr["base_y"]]),
            float(d.qpos[self._qadr["base_yaw"]]),
        )

    def tip_positions(self) -> np.ndarray:
        """World positions (2, 3) of the two fingertips' contact sites (right, left)."""
        return np.array([self.data.site_xpos[s] for s in self._tip_site])

    def fingertip_deflection(
        self, force: float, direction: tuple[float, float, float], tip: int = 0, settle: float = 2.0
    ) -> np.ndarray:
        """Displacement (m, world frame) of fingertip ``tip`` (0 right, 1 left) under a steady
        external ``force`` (N) along ``direction``, applied at its contact site; the load is
        removed afterwards. Used to check the paper's 5 N -> 4 cm calibration."""
        m, d = self.model, self.data
        site = self._tip_site[tip]
        body = int(m.site_bodyid[site])
        u = np.asarray(direction, float)
        u = u / np.linalg.norm(u)
        p0 = d.site_xpos[site].copy()
        try:
            for _ in range(round(settle * self.control_rate)):
                F = force * u
                d.xfrc_applied[body, :3] = F
                d.xfrc_applied[body, 3:] = np.cross(d.site_xpos[site] - d.xipos[body], F)
                self.step_tick()
        finally:
            d.xfrc_applied[body] = 0.0
        return np.asarray(d.site_xpos[site] - p0)

    # ----------------------------------------------------------------- objects
    def object_pose(self, name: str) -> tuple[float, float, float, float]:
        """(x, y, z, yaw) of object ``name`` in the surface frame."""
        body = self._object_body(name)
        d = self.data
        x, y, z = (float(v) for v in d.xpos[body])
        w, qx, qy, qz = d.xquat[body]
        yaw = math.atan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
        return x, y, z, yaw

    def _object_body(self, name: str) -> int:
        if name not in self.info.object_bodies:
            raise InvalidInputError(
                f"no object named {name!r}; objects: {', '.join(self.info.object_bodies) or 'none'}"
            )
        return int(self.model.body(self.info.object_bodies[name]).id)

    def set_object_pose(
        self, name: str, x: float, y: float, yaw: float = 0.0, z: float | None = None
    ) -> None:
        """Teleport object ``name`` to rest at (x, y) with ``yaw`` (for resets between trials)."""
        body = self._object_body(name)
        jnt = int(self.model.body_jntadr[body])
        qa = int(self.model.jnt_qposadr[jnt])
        va = int(self.model.jnt_dofadr[jnt])
        zz = self.info.object_rest_z[name] + 0.0002 if z is None else z
        d = self.data
        d.qpos[qa : qa + 3] = (x, y, zz)
        d.qpos[qa + 3 : qa + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        d.qvel[va : va + 6] = 0.0
        mujoco.mj_forward(self.model, d)
        self._gt_cache = None

    def ground_truth(self) -> Any:
        """The world's true state now (cached per tick); see :mod:`vpec_sim.groundtruth`."""
        return self._fields()[0]

    def wide_pressure(self) -> np.ndarray:
        """Ground-truth pressure (Pa) now on the wide grid covering the table around the sensor
        (:data:`vpec_sim.groundtruth.WIDE_ORIGIN`, ``WIDE_SHAPE``), for the oracle."""
        wide = self._fields(wide=True)[1]
        assert wide is not None
        return wide

    def _fields(self, wide: bool = False) -> tuple[Any, np.ndarray | None]:
        wide = wide or self.keep_history
        if self._gt_cache is None or (wide and self._gt_cache[1] is None):
            from vpec_sim.groundtruth import compute_ground_truth

            self._gt_cache = compute_ground_truth(self, wide=wide)
        out: tuple[Any, np.ndarray | None] = self._gt_cache
        return out

    @property
    def pressure_model(self) -> Any:
        """The (lazily built) ground-truth pressure model of this world."""
        if self._pressure is None:
            from vpec_sim.groundtruth import PressureModel

            self._pressure = PressureModel(self)
        return self._pressure
