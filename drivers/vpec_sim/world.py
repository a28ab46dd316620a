"""The lock-step simulated world: a MuJoCo model of a scene, stepped at a control rate, with
Stretch-like joint controllers (speed, acceleration and effort limits, guarded-contact faults)
and switchable imperfections (carpet slip, stick-slip fingertip friction, backlash).

Time advances only when asked (:meth:`World.step_tick`, :meth:`World.advance_to`), never with
the wall clock, so a run is deterministic for a seed.

:class:`World` ties the concerns together, each in its own module:
:mod:`~vpec_sim.actuators` (joint specs, motion profiles, the gripper's aperture map),
:mod:`~vpec_sim.base_motion` (carpet slip), :mod:`~vpec_sim.friction` (stick-slip fingertips),
:mod:`~vpec_sim.visuals` (deformation cues drawn for the cameras), :mod:`~vpec_sim.poses`
(object poses), :mod:`~vpec_sim.pacing` (real-time mode) and :mod:`~vpec_sim.groundtruth`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from vpec_sim.actuators import (
    EFFORT_TAU,
    Axis,
    make_axes,
    pneu_pressure,
    tendon_theta,
)
from vpec_sim.base_motion import BaseMove, start_move
from vpec_sim.friction import TipFriction, set_pair_friction, update_stick_slip
from vpec_sim.model import (
    PNEU_K,
    PNEU_LINK_LEN,
    PNEU_LINKS,
    PNEU_MAX_TORQUE,
    PNEU_RADIUS,
    TENDON_MAX_TORQUE,
    ModelInfo,
    build_mjcf,
    pneumatic_rest,
    tendon_aperture,
)
from vpec_sim.pacing import Pacer
from vpec_sim.poses import object_pose, set_object_pose
from vpec_sim.proprioception import (
    GRAVITY_FEED_FORWARD,
    GUARD_HOLD_S,
    StepperDraw,
    StepperEffort,
    dynamixel_load,
    unit_stiffness_scale,
)
from vpec_sim.scene import Scene, load_scene
from vpec_sim.visuals import (
    Lip,
    Tip,
    flare_lips,
    flare_lips_by_force,
    spring_torque,
    squash_tips,
    swell_ribs,
)
from vpec_skills.errors import InvalidInputError

__all__ = ["World"]


class World:
    """A simulated scene: model, data, joint controllers, imperfections and the clock.

    Args:
        scene: a :class:`Scene`, preset name, YAML path or dict.
        seed: seeds every random imperfection (carpet slip noise, the joints' friction and the
            battery's drift).
        control_rate: control ticks per second (commands and frames happen on ticks).
        gripper_unit: which unit of the gripper's design is mounted; its fingertips'
            stiffness differs from the design's by up to 15 %, drawn from the unit's own seed,
            not the world's (:func:`~vpec_sim.proprioception.unit_stiffness_scale`).
        overrides: top-level scene keys to replace (e.g. ``gripper="pneumatic"``).
    """

    def __init__(
        self,
        scene: Scene | str | Path | dict[str, Any] | None = None,
        seed: int | None = None,
        control_rate: float | None = None,
        gripper_unit: int = 0,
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
        self.gripper_unit = int(gripper_unit)
        self.stiffness_scale = unit_stiffness_scale(self.gripper_unit)
        self._scale_fingers(self.stiffness_scale)
        self.control_rate = float(sc.control_rate)
        self.n_sub = max(1, round(1.0 / (sc.control_rate * sc.timestep)))
        self.dt = 1.0 / (self.control_rate * self.n_sub)
        self.tick = 0
        self._gt_cache: Any = None
        self._pressure: Any = None
        self.keep_history = False
        self.history: dict[int, Any] = {}
        self.realtime = False
        self._pacer = Pacer()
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
            for n in ("lift", "arm", "base_x", "base_y")
        }
        self._pair_ids = [
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_PAIR, p) for p in self.info.tip_pairs
        ]
        self._pair_tips = [
            0 if m.geom(int(m.pair_geom1[p])).name.startswith("r_") else 1 for p in self._pair_ids
        ]
        self._tip_site = [m.site(f"{s}_tip_site").id for s in ("r", "l")]
        self._palm = int(m.body("palm").id)
        self._lips: list[Lip] = []
        self._ribs: list[tuple[int, np.ndarray]] = []
        for g in range(m.ngeom):
            name = m.geom(g).name
            if name.endswith("_lip"):
                cup = int(m.geom(name.replace("_lip", "_cup")).id)
                self._lips.append((cup, g, m.geom_size[g].copy(), float(m.geom_pos[g, 2])))
            elif "_rib" in name:
                self._ribs.append((g, m.geom_size[g].copy()))
        self._flexures = [int(m.joint(m.geom(cup).name.split("_")[0] + "_flex2").id)
                          for cup, *_ in self._lips]
        self._hanging = [0.0] * len(self._flexures)
        self._mechanical = self.scene.cues == "mechanical"
        self._squashed: list[Tip] = []
        if self.info.gripper == "pneumatic":
            for s in ("r", "l"):
                seg = m.geom(f"{s}_seg{PNEU_LINKS - 1}")
                jnt = m.joint(f"{s}_squash")
                qadr = int(jnt.qposadr[0])
                sag = 9.81 * float(m.body_subtreemass[jnt.bodyid[0]]) / float(jnt.stiffness[0])
                rest = float(m.qpos_spring[qadr]) - sag
                self._squashed.append((int(m.geom(self.info.bulge_geoms[seg.name]).id), qadr,
                                       int(seg.bodyid[0]), rest, float(seg.size[0]),
                                       PNEU_LINK_LEN))
        self._stick_slip = bool(self.scene.imperfections.stick_slip)
        if self.info.gripper == "tendon":
            self._close_q = [int(m.joint(f"{s}_close").qposadr[0]) for s in ("r", "l")]

    # ----------------------------------------------------------------- set-up
    def _scale_fingers(self, scale: float) -> None:
        """Scale this unit's fingertip spring against its design's: the finger joints'
        stiffness, and the rubber's contact stiffness with every surface (a contact's
        stiffness goes as one over its time constant squared)."""
        m = self.model
        for j in range(m.njnt):
            name = m.joint(j).name
            if name[:2] in ("r_", "l_") and not name.endswith("_close"):
                m.jnt_stiffness[j] *= scale
        for pair in self.info.tip_pairs:
            p = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_PAIR, pair)
            m.pair_solref[p, 0] /= math.sqrt(scale)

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
        self.axes: dict[str, Axis] = make_axes(
            self.info.gripper, start, self.scene.robot.gripper, imp
        )
        self._base_move = BaseMove()
        self.faults: set[str] = set()
        self.runstop = False
        grip = self.axes["gripper"].motor
        if self.info.gripper == "tendon":
            th = tendon_theta(grip)
            for q in self._close_q:
                d.qpos[q] = th
        else:
            tau = pneu_pressure(grip) * PNEU_MAX_TORQUE
            for side in ("r", "l"):
                for i in range(PNEU_LINKS):
                    d.qpos[m.joint(f"{side}_bend{i}").qposadr[0]] = pneumatic_rest(i) + tau / PNEU_K
        self._apply_ctrl()
        mujoco.mj_forward(m, d)
        self._tips = [
            TipFriction(True, (float(d.site_xpos[s][0]), float(d.site_xpos[s][1])))
            for s in self._tip_site
        ]
        self._axis_list = list(self.axes.values())
        feel = np.random.default_rng([self.scene.seed if seed is None else seed, 0xEF])
        self.steppers = {
            j: StepperEffort(self.axes[j].spec.max_effort, StepperDraw.draw(j, feel),
                             GRAVITY_FEED_FORWARD.get(j, 0.0))
            for j in ("lift", "arm", "base")
        }
        self._over: dict[str, float] = {}
        self._set_friction()
        self._gt_cache = None
        self.history = {}
        self._pacer.reset()
        # Let the fingers and objects settle without advancing the clock's tick count.
        for _ in range(int(0.3 / self.dt)):
            self._physics_step(advance_profiles=False)
        d.time = 0.0
        # Settled in the air, each distal flexure carries the finger's own weight (a press bends
        # it the other way, so a start already pressed counts no hanging load).
        self._hanging = [min(0.0, spring_torque(m, d, j)) for j in self._flexures]
        self._visuals_stale = True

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
            self._pacer.wait(self.time)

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
        """The cues of this gripper: the cup lips (tendon; from the flexures with mechanical
        cues, else from the cups' contact forces), or the bellows from inflation and the tips'
        squash (pneumatic)."""
        m, d = self.model, self.data
        if self.info.gripper == "tendon":
            if self._mechanical:
                flare_lips(m, d, self._lips, self._flexures, self._hanging)
            else:
                flare_lips_by_force(m, d, self._lips, self.pressure_model.contacts())
            return
        swell_ribs(m, self._ribs, max(0.0, float(d.ctrl[self._grip_act[0]])))
        squash_tips(m, d, self._squashed)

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
        u = tendon_theta(g) if self.info.gripper == "tendon" else pneu_pressure(g)
        for a in self._grip_act:
            d.ctrl[a] = u
        yaw = float(d.qpos[self._qadr["base_yaw"]])
        x, y = self._base_move.position(ax["base"].motor, yaw)
        d.ctrl[self._act["base_x"]] = x
        d.ctrl[self._act["base_y"]] = y
        d.ctrl[self._act["base_yaw"]] = 0.0

    def _raw_efforts(self) -> dict[str, float]:
        """Each joint's effort this physics step before the firmware's filter: the steppers'
        commanded current (:class:`~vpec_sim.proprioception.StepperEffort`, filtered there),
        the Dynamixels' load (wrist yaw, tendon gripper) and the pneumatic pump's pressure error."""
        d = self.data
        f = d.actuator_force
        ax = self.axes
        act, v = self._act, self._vadr
        t = float(d.time)
        bx, by = float(f[act["base_x"]]), float(f[act["base_y"]])
        yaw = float(d.qpos[self._qadr["base_yaw"]])
        c, sn = math.cos(yaw), math.sin(yaw)
        base_v = c * float(d.qvel[v["base_x"]]) + sn * float(d.qvel[v["base_y"]])
        st = self.steppers
        out = {
            "lift": st["lift"].step(self.dt, t, float(f[act["lift"]]), float(d.qvel[v["lift"]])),
            "arm": st["arm"].step(self.dt, t, float(f[act["arm"]]), float(d.qvel[v["arm"]])),
            "base": st["base"].step(self.dt, t, c * bx + sn * by, base_v),
            "wrist_yaw": float(f[act["wrist_yaw"]]) / ax["wrist_yaw"].spec.max_effort,
        }
        g = self._grip_act
        if self.info.gripper == "tendon":
            out["gripper"] = -0.5 * (float(f[g[0]]) + float(f[g[1]])) / TENDON_MAX_TORQUE
        else:
            out["gripper"] = float(d.ctrl[g[0]]) - pneu_pressure(self.aperture())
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
        if self._stick_slip and update_stick_slip(
            self._tips, self.data.site_xpos, self._tip_site, self.dt,
            self.scene.imperfections.slip_speed,
        ):
            self._set_friction()
        raw = self._raw_efforts()
        a = self.dt / EFFORT_TAU
        for name, ax in self.axes.items():
            if name in self.steppers:
                ax.effort = raw[name]
            else:
                ax.effort += (raw[name] - ax.effort) * a
            if not advance_profiles or ax.faulted:
                continue
            if abs(ax.effort) > min(ax.limit, 0.999):
                since = self._over.setdefault(name, float(self.data.time))
                if self.data.time - since >= GUARD_HOLD_S - 1e-9:
                    ax.faulted = True
                    self.faults.add(f"{name}:effort_limit")
                    self._halt(name)
            else:
                self._over.pop(name, None)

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
        set_pair_friction(
            self.model, self._pair_ids, self._pair_tips, self._tips, self.scene.imperfections
        )

    # ----------------------------------------------------------------- commands
    def command(self, joint: str, goal: float) -> None:
        """Move ``joint``'s motor toward ``goal`` (clipped to its limits); clears its fault."""
        if not math.isfinite(goal):
            raise InvalidInputError(f"{joint}: target must be finite, got {goal}")
        ax = self.axes[joint]
        ax.faulted = False
        self.faults.discard(f"{joint}:effort_limit")
        self._over.pop(joint, None)
        goal = float(np.clip(goal, ax.spec.lo, ax.spec.hi))
        if joint == "base":
            self._start_base_move(goal)
        ax.goal = goal

    def _start_base_move(self, goal: float) -> None:
        yaw = float(self.data.qpos[self._qadr["base_yaw"]])
        self._base_move = start_move(
            self._base_move, self.axes["base"].motor, goal, yaw, self.scene.imperfections,
            self.rng,
        )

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
        """Efforts as a Stretch reports them, signed fractions of each joint's full effort: the
        steppers' filtered commanded current in ticks, the Dynamixels' load in 0.1 % steps."""
        out = {n: dynamixel_load(float(a.effort)) for n, a in self.axes.items()}
        for name, st in self.steppers.items():
            out[name] = st.reading()
        return out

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
        return object_pose(self.data, self._object_body(name))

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
        zz = self.info.object_rest_z[name] + 0.0002 if z is None else z
        set_object_pose(self.model, self.data, self._object_body(name), x, y, zz, yaw)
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
