"""MJCF generation: the project's own Stretch-like robot, the two soft grippers, the table, the
optional Sensel Morph, objects, cameras and lights, all built from a :class:`Scene`.

World frame = surface frame: origin at the sensor's (row 0, col 0) corner, x along its 185-taxel
side, y along its 105-taxel side, z up, z = 0 on the pressed surface (the sensor's top when there
is one, else the table top). The robot stands beside the table at y < 0; its base drives along x,
its arm telescopes along +y over the table, and the gripper points down.

Contact filtering (contype / conaffinity bits): the surface, objects and gripper contact geoms use
explicit ``<pair>`` elements (per-pair friction and softness, as thin objects need); robot links
collide with the surface and objects dynamically; the two fingers' contact geoms collide with each
other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vpec_sim.objects import object_geoms
from vpec_sim.scene import SENSOR_H, SENSOR_W, Scene
from vpec_skills.errors import InvalidInputError

SENSOR_THICKNESS = 0.0065
HIDDEN_GROUP = 3
"""Geom group the cameras do not draw (MuJoCo shows groups 0-2 by default): the table look's
sensor slab and the table's collision plane below it, which are felt but not seen. Off the
sensor that plane lies 6.5 mm under the drawn top, so the look suits scenes that press the
sensor (the campaigns), not objects resting beside it."""
TABLE_HEIGHT = 0.74
TABLE_SIZE = (1.0, 0.7)
BASE_Y = -0.43
ARM_OFFSET = 0.25
WRIST_DROP = 0.055
ARM_MAX = 0.52
LIFT_MAX = 1.1

NOSLIP_ITERATIONS = 10
"""Iterations of MuJoCo's no-slip solver, run after the main one on the friction dimensions.
MuJoCo's soft contacts let a contact slide at a speed proportional to any sustained tangential
load, however far inside the friction cone: a pinched penny slid down the cups at 34 um/s with
2 % of its friction in use and fell out 45 s into the hold. Rubber pressed on copper with so
little of its friction in use does not slide; with the pass the penny creeps 4.7 um/s. A stiffer
tip-object impedance instead changes the normal response and squeezed pills and pennies out of
the pinch (docs/simulation.md, Contacts)."""
ROLLING = 0.0005
"""Rolling resistance (m: the resisting torque per newton of normal force) of an object that
can roll against the surface. Without it a cable the rising fingertips brush rolls on at a steady
23 mm/s for as long as the table lasts (sim, cable segment, docs/notebook/grasp-2026-12-24b.md);
0.5 mm stops a 2 mm cable within a few milliseconds and lets a battery roll only when pushed at
about 7 % of its weight."""
OBJ_SOFT = 'solref="0.004 1" solimp="0.95 0.99 0.0005"'
GRIP_SOFT = 'solref="0.004 1" solimp="0.99 0.999 0.0005"'
BIT_SURFACE, BIT_LINK, BIT_OBJECT, BIT_LEFT, BIT_RIGHT = 1, 2, 4, 8, 16

# Tendon gripper: rest shape of one finger in its own plane, (outward, down) metres from the root.
TENDON_ROOT_X = 0.022
TENDON_POINTS = ((0.0, 0.0), (0.040, -0.030), (0.048, -0.075), (0.014, -0.115))
CUP_OFFSET = (-0.013, -0.009)
CUP_RADIUS = 0.0095
CUP_HALF_HEIGHT = 0.0035
CUP_DEPTH = 0.0015
CUP_PIVOT = 0.004
LIP_FLARE = 0.0035
"""Radial spread (m) of a cup's rubber lip at :data:`LIP_FLARE_REF_N` on that cup; it grows
with the square root of the cup's force (a thin skirt folds out easily, then stiffens)."""
LIP_SWELL = 0.0006
"""Growth (m) of the lip's half-height at :data:`LIP_FLARE_REF_N` (the rolled-out rubber)."""
LIP_FLARE_REF_N = 5.0
LIP_FLARE_MAX_N = 12.0
"""Cup force (N) past which the lip spreads no further."""
LIP_RGBA = "0.48 0.5 0.54 1"
"""The thin skirt shows lighter than the cup's body, so its edge stands out as it spreads."""
TENDON_FLEX_K = 4.5
TENDON_FLEX_K_OUT = 6.0
TENDON_FLEX_DAMP = 0.06
TENDON_TIP_K = 0.5
TENDON_TIP_DAMP = 0.004
TENDON_ROOT_SPRING = 0.05
TENDON_KP = 25.0
TENDON_MAX_TORQUE = 1.2

# Pneumatic gripper (SoftGripping-style): straight silicone fingers of N links.
PNEU_ROOT_X = 0.030
PNEU_LINKS = 6
PNEU_LINK_LEN = 0.017
PNEU_RADIUS = 0.0085
PNEU_K = 0.3
PNEU_K_OUT = 0.8
PNEU_DAMP = 0.006
PNEU_PRECURL = 0.15
PNEU_SPLAY = 0.45
PNEU_AXIAL_K = 250.0
PNEU_MAX_TORQUE = 0.035
BULGE_HIDDEN_Z = -5.0
"""Where (m) an unsquashed pneumatic tip's bulge waits, out of every camera's sight."""
FLEXURE_LEVER_M = 0.038
"""Mechanical cues: the tendon finger's distal flexure spring torque per newton of its cup's
force in the sim's straight presses (0.071 N m at 3.8 N over two cups, 0.167 at 8.9 N:
docs/notebook/views-2026-12-23.md); the lip reads the torque as a force at this lever."""
SQUASH_REF_M = 0.004
"""Mechanical cues: the pneumatic finger's axial spring compression (m) past its hanging length
at which its tip's squash is full (about 1 N per finger at 250 N/m)."""
SQUASH_MIN = 0.05
"""Mechanical cues: squash (fraction of full) under which the tip shows none."""
SQUASH_SPREAD = 0.3
"""Mechanical cues: how far the squashed tip spreads, in the finger's radius, when full."""
PNEU_RGBA = "0.93 0.93 0.9 1"


@dataclass
class ModelInfo:
    """Names and numbers the world needs about a generated model."""

    gripper: str
    contact_geoms: list[str] = field(default_factory=list)
    tip_geoms: list[str] = field(default_factory=list)
    tip_bodies: list[str] = field(default_factory=list)
    surface_geoms: list[str] = field(default_factory=list)
    sensor_geom: str | None = None
    object_bodies: dict[str, str] = field(default_factory=dict)
    object_geoms: dict[str, list[str]] = field(default_factory=dict)
    object_rest_z: dict[str, float] = field(default_factory=dict)
    cameras: list[str] = field(default_factory=list)
    tip_pairs: list[str] = field(default_factory=list)
    bulge_geoms: dict[str, str] = field(default_factory=dict)
    """Pneumatic only: each finger's distal segment geom -> the visual-only bulge of its
    squashed tip."""
    lights: dict[str, str] = field(default_factory=dict)
    tip_drop: float = 0.0
    floor_z: float = 0.0
    base_y: float = BASE_Y
    start: dict[str, float] = field(default_factory=dict)


def _f(*v: float) -> str:
    return " ".join(f"{x:.6g}" for x in v)


def lookat_xyaxes(pos: tuple[float, float, float], target: tuple[float, float, float]) -> str:
    """MuJoCo ``xyaxes`` for a camera at ``pos`` looking at ``target`` with world z up."""
    p, t = np.asarray(pos, float), np.asarray(target, float)
    f = t - p
    f /= np.linalg.norm(f)
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    return _f(*right, *up)


def _texture_xml(scene: Scene) -> str:
    r, g, b = scene.table_color
    dark = (r * 0.8, g * 0.8, b * 0.8)
    tex = scene.table_texture
    if tex == "plain":
        return (
            f'<texture name="table_tex" type="2d" builtin="flat" rgb1="{_f(r, g, b)}" '
            f'rgb2="{_f(r, g, b)}" width="64" height="64"/>'
        )
    if tex == "checker":
        return (
            f'<texture name="table_tex" type="2d" builtin="checker" rgb1="{_f(r, g, b)}" '
            f'rgb2="{_f(*dark)}" width="256" height="256"/>'
        )
    if tex == "patterned":
        r2, g2, b2 = (g * 0.7, b * 0.7, r * 0.7)
        return (
            f'<texture name="table_tex" type="2d" builtin="checker" rgb1="{_f(r, g, b)}" '
            f'rgb2="{_f(r2, g2, b2)}" mark="cross" markrgb="{_f(*dark)}" width="64" height="64"/>'
        )
    if tex == "wood":
        return (
            f'<texture name="table_tex" type="2d" builtin="gradient" rgb1="{_f(r, g, b)}" '
            f'rgb2="{_f(*dark)}" mark="random" random="0.08" markrgb="{_f(*dark)}" '
            f'width="256" height="256"/>'
        )
    return (
        f'<texture name="table_tex" type="2d" builtin="flat" rgb1="{_f(r, g, b)}" '
        f'rgb2="{_f(r, g, b)}" mark="random" random="0.15" markrgb="{_f(*dark)}" '
        f'width="512" height="512"/>'
    )


def cup_mesh_xml(sides: int = 16) -> str:
    """A convex prism approximating the suction cup (flat faces give multi-point contacts)."""
    ang = [2 * math.pi * (i + 0.5) / sides for i in range(sides)]
    r = CUP_RADIUS / math.cos(math.pi / sides) ** 0.5
    verts = []
    for z in (-CUP_HALF_HEIGHT, CUP_HALF_HEIGHT):
        verts += [r * math.cos(a) for a in ang[:0]]
        for a in ang:
            verts += [r * math.cos(a), r * math.sin(a), z]
    return f'<mesh name="cup_mesh" vertex="{_f(*verts)}"/>'


def tendon_tip_local() -> tuple[float, float]:
    """Cup bottom centre of a tendon finger at rest, (outward, down) from its root (m)."""
    x3, z3 = TENDON_POINTS[-1]
    return x3 + CUP_OFFSET[0], z3 + CUP_OFFSET[1] - CUP_HALF_HEIGHT


def tendon_aperture(theta: float) -> float:
    """Rigid-kinematics aperture (m, 0 = cups touching) at closing angle ``theta`` (rad)."""
    xo, zo = tendon_tip_local()
    x = TENDON_ROOT_X + xo * math.cos(theta) + zo * math.sin(theta)
    return 2.0 * x - 2.0 * CUP_RADIUS


def tendon_gripper_len() -> float:
    """Height (m) from the palm origin to the cup bottoms at rest."""
    return 0.02 - tendon_tip_local()[1]


def pneumatic_rest(i: int) -> float:
    """Rest angle (rad, + = curling inward) of a pneumatic finger's hinge ``i``."""
    return -PNEU_SPLAY if i == 0 else PNEU_PRECURL


def pneumatic_tip(tau: float) -> tuple[float, float]:
    """Free-air (outward, down) position of a pneumatic finger's tip end for hinge torque tau."""
    theta = 0.0
    x, z = 0.0, 0.0
    for i in range(PNEU_LINKS):
        theta += pneumatic_rest(i) + tau / PNEU_K
        x -= PNEU_LINK_LEN * math.sin(theta)
        z -= PNEU_LINK_LEN * math.cos(theta)
    return x, z


def pneumatic_aperture(pressure: float) -> float:
    """Free-air aperture (m, 0 = tips touching) at inflation ``pressure`` (fraction of max)."""
    x, _ = pneumatic_tip(pressure * PNEU_MAX_TORQUE)
    return 2.0 * (PNEU_ROOT_X + x) - 2.0 * PNEU_RADIUS


def pneumatic_gripper_len() -> float:
    """Height (m) from the palm origin to the lowest point of the fingers at rest."""
    return 0.02 - pneumatic_tip(0.0)[1] + PNEU_RADIUS


def _tendon_finger(side: int, info: ModelInfo, rgba_flex: str, rgba_cup: str) -> str:
    """One tendon finger; side +1 = right (+x), -1 = left."""
    name = "r" if side > 0 else "l"
    bits = (BIT_RIGHT, BIT_LEFT) if side > 0 else (BIT_LEFT, BIT_RIGHT)
    pts = TENDON_POINTS
    # Hinge axis y; positive rotation of the right finger swings its tip toward -x (closing).
    ax = "0 1 0" if side > 0 else "0 -1 0"
    xml = [
        f'<body name="{name}_root" pos="{_f(side * TENDON_ROOT_X, 0, -0.02)}">',
        f'<joint name="{name}_close" axis="{ax}" range="-0.6 0.6" limited="true" '
        f'stiffness="{TENDON_ROOT_SPRING}" damping="0.02" armature="2e-5"/>',
        '<inertial pos="0 0 0" mass="0.004" diaginertia="1e-7 1e-7 1e-7"/>',
    ]
    depth = 1
    for i in range(len(pts) - 1):
        x0, z0 = pts[i]
        x1, z1 = pts[i + 1]
        dx, dz = (x1 - x0) * side, z1 - z0
        seg_len = math.hypot(dx, dz)
        if i > 0:
            xml.append(
                f'<body name="{name}_flex{i}" '
                f'pos="{_f(side * (x0 - pts[i - 1][0]), 0, z0 - pts[i - 1][1])}">'
            )
            depth += 1
        else:
            xml.append(f'<body name="{name}_flex{i}" pos="0 0 0">')
            depth += 1
        xml.append(
            f'<joint name="{name}_flex{i}" axis="{ax}" stiffness="{TENDON_FLEX_K}" '
            f'damping="{TENDON_FLEX_DAMP}" armature="2e-5" range="-0.8 0.8"/>'
        )
        xml.append(
            f'<joint name="{name}_flexo{i}" axis="1 0 0" stiffness="{TENDON_FLEX_K_OUT}" '
            f'damping="{TENDON_FLEX_DAMP}" armature="2e-5" range="-0.8 0.8"/>'
        )
        xml.append(
            f'<geom name="{name}_strip{i}" type="box" size="{_f(0.0006, 0.0075, seg_len / 2)}" '
            f'pos="{_f(dx / 2, 0, dz / 2)}" euler="0 {math.atan2(dx, dz):.5g} 0" '
            f'rgba="{rgba_flex}" mass="0.003" contype="{BIT_LINK}" '
            f'conaffinity="{BIT_SURFACE | BIT_OBJECT}" '
            f'group="1"/>'
        )
    x3, z3 = pts[-1]
    x2, z2 = pts[-2]
    cx, cz = CUP_OFFSET
    # The rubber cup tilts about a point just above its rim, so a pinch force at the rim
    # barely tilts it while a load on one side of the rim levels it.
    pivot = _f(side * cx, 0, cz - CUP_HALF_HEIGHT + CUP_PIVOT)
    geom = f"{name}_cup"
    xml.append(f'<body name="{name}_tip" pos="{_f(side * (x3 - x2), 0, z3 - z2)}">')
    xml.append(
        f'<joint name="{name}_tipy" axis="0 1 0" pos="{pivot}" stiffness="{TENDON_TIP_K}" '
        f'damping="{TENDON_TIP_DAMP}" armature="1e-5" range="-0.7 0.7"/>'
    )
    xml.append(
        f'<joint name="{name}_tipx" axis="1 0 0" pos="{pivot}" stiffness="{TENDON_TIP_K}" '
        f'damping="{TENDON_TIP_DAMP}" armature="1e-5" range="-0.7 0.7"/>'
    )
    xml.append(
        f'<geom name="{name}_stem" type="capsule" fromto="0 0 0 {_f(side * cx, 0, cz + 0.002)}" '
        f'size="0.005" rgba="{rgba_cup}" mass="0.001" contype="0" conaffinity="0"/>'
    )
    xml.append(
        f'<geom name="{geom}" type="mesh" mesh="cup_mesh" '
        f'pos="{_f(side * cx, 0, cz)}" rgba="{rgba_cup}" mass="0.004" '
        f'contype="{bits[0]}" conaffinity="{bits[1]}" condim="4" friction="1.2 0.02 0.001"/>'
    )
    xml.append(
        f'<geom name="{name}_lip" type="cylinder" size="{_f(CUP_RADIUS * 1.06, 0.0008)}" '
        f'pos="{_f(side * cx, 0, cz - CUP_HALF_HEIGHT + 0.0008)}" rgba="{LIP_RGBA}" mass="0.0001" '
        f'contype="0" conaffinity="0" group="2"/>'
    )
    xml.append(
        f'<site name="{name}_tip_site" pos="{_f(side * cx, 0, cz - CUP_HALF_HEIGHT)}" '
        'size="0.002"/>'
    )
    xml.append("</body>")
    xml.extend(["</body>"] * (depth - 1))
    xml.append("</body>")
    info.contact_geoms.append(geom)
    info.tip_geoms.append(geom)
    info.tip_bodies.append(f"{name}_tip")
    return "\n".join(xml)


def _pneumatic_finger(side: int, info: ModelInfo) -> str:
    name = "r" if side > 0 else "l"
    bits = (BIT_RIGHT, BIT_LEFT) if side > 0 else (BIT_LEFT, BIT_RIGHT)
    ax = "0 1 0" if side > 0 else "0 -1 0"
    rgba = PNEU_RGBA
    xml = [
        f'<body name="{name}_root" pos="{_f(side * PNEU_ROOT_X, 0, -0.02)}">',
        f'<joint name="{name}_squash" type="slide" axis="0 0 1" stiffness="{PNEU_AXIAL_K}" '
        'damping="0.8" armature="0.002" range="-0.002 0.03"/>',
        '<inertial pos="0 0 0" mass="0.003" diaginertia="1e-7 1e-7 1e-7"/>',
    ]
    for i in range(PNEU_LINKS):
        pos = f"0 0 {-PNEU_LINK_LEN:.6g}" if i > 0 else "0 0 0"
        xml.append(f'<body name="{name}_link{i}" pos="{pos}">')
        xml.append(
            f'<joint name="{name}_bend{i}" axis="{ax}" stiffness="{PNEU_K}" '
            f'springref="{pneumatic_rest(i):.5g}" ref="0" damping="{PNEU_DAMP}" armature="2e-5" '
            f'range="-1.0 1.2"/>'
        )
        if i in (0, PNEU_LINKS // 2):
            xml.append(
                f'<joint name="{name}_twist{i}" axis="1 0 0" stiffness="{PNEU_K_OUT}" '
                f'damping="{PNEU_DAMP}" armature="2e-5" range="-0.6 0.6"/>'
            )
        geom = f"{name}_seg{i}"
        r = PNEU_RADIUS * (1.0 - 0.15 * i / PNEU_LINKS)
        xml.append(
            f'<geom name="{geom}" type="capsule" fromto="0 0 0 0 0 {-PNEU_LINK_LEN:.6g}" '
            f'size="{r:.6g}" rgba="{rgba}" mass="0.004" contype="{bits[0]}" '
            f'conaffinity="{bits[1]}" condim="4" friction="1.0 0.02 0.001"/>'
        )
        xml.append(
            f'<geom name="{name}_rib{i}" type="box" '
            f'size="{_f(r * 0.55, r * 1.15, PNEU_LINK_LEN * 0.28)}" '
            f'pos="{_f(side * r * 0.55, 0, -PNEU_LINK_LEN / 2)}" rgba="0.85 0.86 0.83 1" '
            f'mass="0.0005" contype="0" conaffinity="0" group="2"/>'
        )
        info.contact_geoms.append(geom)
    xml.append(
        f'<site name="{name}_tip_site" pos="0 0 {-PNEU_LINK_LEN - PNEU_RADIUS * 0.85:.6g}" '
        'size="0.002"/>'
    )
    info.tip_geoms.append(f"{name}_seg{PNEU_LINKS - 1}")
    info.tip_bodies.append(f"{name}_link{PNEU_LINKS - 1}")
    xml.extend(["</body>"] * (PNEU_LINKS + 1))
    return "\n".join(xml)


def gripper_xml(gripper: str, info: ModelInfo) -> tuple[str, str, str]:
    """(bodies, tendons, actuators) MJCF fragments of a gripper mounted at the palm body."""
    palm = (
        '<geom name="palm" type="box" size="0.032 0.022 0.012" pos="0 0 -0.008" '
        'rgba="0.12 0.12 0.13 1" mass="0.08" contype="0" conaffinity="0"/>'
    )
    if gripper == "tendon":
        bodies = "\n".join(
            [
                palm,
                '<geom name="motor" type="cylinder" size="0.014 0.02" pos="0 0.03 0.005" '
                'rgba="0.2 0.2 0.22 1" mass="0.05" contype="0" conaffinity="0"/>',
                _tendon_finger(1, info, "0.62 0.64 0.68 1", "0.3 0.32 0.36 1"),
                _tendon_finger(-1, info, "0.62 0.64 0.68 1", "0.3 0.32 0.36 1"),
            ]
        )
        tendons = ""
        acts = (
            "\n".join(
                f'<position name="gripper{s}" joint="{s}_close" kp="{TENDON_KP}" kv="0.15" '
                f'forcerange="{_f(-TENDON_MAX_TORQUE, TENDON_MAX_TORQUE)}" forcelimited="true" '
                'ctrlrange="-0.6 0.6"/>'
                for s in ("_r", "_l")
            )
            .replace('joint="_r_close"', 'joint="r_close"')
            .replace('joint="_l_close"', 'joint="l_close"')
        )
        info.tip_drop = tendon_gripper_len()
        return bodies, tendons, acts
    bodies = "\n".join(
        [
            palm,
            '<geom name="valve" type="box" size="0.01 0.012 0.01" pos="0 0.025 0.004" '
            'rgba="0.1 0.3 0.7 1" mass="0.02" contype="0" conaffinity="0"/>',
            _pneumatic_finger(1, info),
            _pneumatic_finger(-1, info),
        ]
    )
    joints = "".join(
        f'<joint joint="{s}_bend{i}" coef="1"/>' for s in ("r", "l") for i in range(PNEU_LINKS)
    )
    tendons = f'<fixed name="inflate">{joints}</fixed>'
    acts = (
        f'<general name="gripper" tendon="inflate" gainprm="{PNEU_MAX_TORQUE}" '
        'ctrlrange="-0.45 1.0" ctrllimited="true"/>'
    )
    info.tip_drop = pneumatic_gripper_len()
    return bodies, tendons, acts


def _start_pose(scene: Scene, info: ModelInfo, floor_z: float) -> tuple[float, float]:
    """(lift, arm) joint positions of the scene's robot start; refuses one out of reach."""
    start = scene.robot
    lift0 = start.height + info.tip_drop + WRIST_DROP - floor_z
    arm0 = start.y - BASE_Y - ARM_OFFSET
    if not (0.0 <= arm0 <= ARM_MAX):
        lo, hi = BASE_Y + ARM_OFFSET, BASE_Y + ARM_OFFSET + ARM_MAX
        raise InvalidInputError(
            f"robot.y = {start.y:.3f} m is out of the arm's reach ({lo:.3f} .. {hi:.3f} m)"
        )
    if not (0.0 <= lift0 <= LIFT_MAX):
        raise InvalidInputError(
            f"robot.height = {start.height:.3f} m is out of the lift's range for this table"
        )
    return lift0, arm0


PATTERN_REPEAT = "20 14"
"""Texture repeats of the patterned top: tiles about 2.5 cm across, like a tablecloth's."""


def _table_material_xml(scene: Scene) -> str:
    """The table top's material: its texture's repeat and its gloss (0: the matte default)."""
    g = scene.table_gloss
    repeat = PATTERN_REPEAT if scene.table_texture == "patterned" else "3 2"
    return (
        f'<material name="table_mat" texture="table_tex" texrepeat="{repeat}" '
        f'texuniform="false" specular="{_f(0.1 + 0.5 * g)}" shininess="{_f(0.1 + 0.8 * g)}" '
        f'reflectance="{_f(0.12 * g)}"/>'
    )


def _assets_xml(scene: Scene) -> list[str]:
    """Textures and materials: the table's, the floor's, the tendon cup's mesh, the sky."""
    return [
        _texture_xml(scene),
        _table_material_xml(scene),
        '<texture name="floor_tex" type="2d" builtin="checker" rgb1="0.55 0.5 0.45" '
        'rgb2="0.5 0.45 0.4" width="128" height="128"/>',
        '<material name="floor_mat" texture="floor_tex" texrepeat="8 8"/>',
        cup_mesh_xml() if scene.gripper == "tendon" else "",
        '<texture name="sky" type="skybox" builtin="flat" rgb1="0.93 0.93 0.93" '
        'rgb2="0.93 0.93 0.93" '
        'width="16" height="16"/>',
    ]


def _table_xml(scene: Scene, info: ModelInfo, z_table: float, floor_z: float) -> list[str]:
    """The floor, the table and its legs, the pneumatic tips' bulges, the sensor and the
    markers; records the surfaces (and bulges) in ``info``."""
    cx, cy = SENSOR_W / 2, SENSOR_H / 2
    flush = scene.sensor and scene.sensor_look == "table"
    hidden = f' group="{HIDDEN_GROUP}"' if flush else ""
    z_top = 0.0 if flush else z_table
    world = [
        f'<geom name="floor" type="plane" pos="0 0 {floor_z:.6g}" size="3 3 0.1" '
        'material="floor_mat" '
        'contype="0" conaffinity="0"/>',
        f'<geom name="table" type="plane" pos="{_f(cx, cy + 0.1, z_table)}" '
        f'size="{_f(TABLE_SIZE[0] / 2, TABLE_SIZE[1] / 2, 0.05)}" material="table_mat" '
        f'contype="{BIT_SURFACE}" conaffinity="0" friction="{scene.table_friction} 0.01 0.001"'
        f'{hidden}/>',
        f'<geom name="table_body" type="box" pos="{_f(cx, cy + 0.1, z_top - 0.02)}" '
        f'size="{_f(TABLE_SIZE[0] / 2, TABLE_SIZE[1] / 2, 0.0199)}" rgba="0.5 0.42 0.32 1" '
        'contype="0" conaffinity="0"/>',
    ]
    if flush:
        world.append(
            f'<geom name="table_top" type="plane" pos="{_f(cx, cy + 0.1, 0.0)}" '
            f'size="{_f(TABLE_SIZE[0] / 2, TABLE_SIZE[1] / 2, 0.05)}" material="table_mat" '
            'contype="0" conaffinity="0"/>'
        )
    for lx in (-1, 1):
        for ly in (-1, 1):
            world.append(
                f'<geom type="box" '
                f'pos="{_f(cx + lx * 0.46, cy + 0.1 + ly * 0.31, (z_table + floor_z) / 2)}" '
                f'size="{_f(0.02, 0.02, (z_table - floor_z) / 2 - 0.03)}" rgba="0.4 0.34 0.26 1" '
                'contype="0" conaffinity="0"/>'
            )
    for side in ("r", "l") if scene.gripper == "pneumatic" else ():
        bulge = f"{side}_bulge"
        info.bulge_geoms[f"{side}_seg{PNEU_LINKS - 1}"] = bulge
        world.append(
            f'<geom name="{bulge}" type="ellipsoid" size="1e-5 1e-5 1e-5" '
            f'pos="0 0 {BULGE_HIDDEN_Z}" rgba="{PNEU_RGBA}" contype="0" conaffinity="0" '
            'group="2"/>'
        )
    info.surface_geoms.append("table")
    if scene.sensor:
        world += _sensor_xml(scene, info, hidden)
    for i, (mx, my) in enumerate(scene.markers):
        world.append(
            f'<geom name="marker{i}" type="cylinder" pos="{_f(mx, my, 0.0002)}" '
            'size="0.0025 0.0002" rgba="1 0 0 1" contype="0" conaffinity="0"/>'
        )
    return world


def _sensor_xml(scene: Scene, info: ModelInfo, hidden: str) -> list[str]:
    """The pressure sensor's slab (and its pad's active area); records it in ``info``."""
    cx, cy = SENSOR_W / 2, SENSOR_H / 2
    look = 'rgba="0.16 0.16 0.17 1"' if scene.sensor_look == "pad" else hidden
    out = [
        f'<geom name="sensor" type="box" pos="{_f(cx, cy + 0.008, -SENSOR_THICKNESS / 2)}" '
        f'size="{_f(SENSOR_W / 2 + 0.005, SENSOR_H / 2 + 0.019, SENSOR_THICKNESS / 2)}" '
        f'{look} contype="{BIT_SURFACE}" conaffinity="0" '
        f'friction="{scene.table_friction} 0.01 0.001"/>'
    ]
    if scene.sensor_look == "pad":
        out.append(
            f'<geom name="sensor_area" type="box" pos="{_f(cx, cy, 0.00005)}" '
            f'size="{_f(SENSOR_W / 2, SENSOR_H / 2, 0.00005)}" rgba="0.22 0.22 0.24 1" '
            'contype="0" conaffinity="0"/>'
        )
    info.surface_geoms.append("sensor")
    info.sensor_geom = "sensor"
    return out


def _lights_cameras_xml(scene: Scene, info: ModelInfo) -> list[str]:
    """The two lamps and the scene's cameras; records their names in ``info``."""
    cx, cy = SENSOR_W / 2, SENSOR_H / 2
    lamp = (
        'diffuse="0.38 0.38 0.36" specular="0.1 0.1 0.1" castshadow="true" cutoff="60" exponent="2"'
    )
    lights = {
        "left": f'<light name="light_left" pos="{_f(cx - 0.45, cy + 0.25, 0.75)}" '
        f'dir="{_f(0.45, -0.25, -0.75)}" {lamp}/>',
        "right": f'<light name="light_right" pos="{_f(cx + 0.5, cy - 0.05, 0.7)}" '
        f'dir="{_f(-0.5, 0.05, -0.7)}" {lamp}/>',
    }
    info.lights = {"left": "light_left", "right": "light_right"}
    out = list(lights.values())
    for cam in scene.cameras:
        out.append(
            f'<camera name="{cam.name}" pos="{_f(*cam.pos)}" '
            f'xyaxes="{lookat_xyaxes(cam.pos, cam.target)}" fovy="{cam.fovy:.6g}"/>'
        )
        info.cameras.append(cam.name)
    return out


def _robot_xml(scene: Scene, floor_z: float, grip_bodies: str) -> str:
    """The Stretch-like robot: base, mast, lift, telescoping arm, wrist and the gripper."""
    start = scene.robot
    return f"""
<body name="base" pos="{_f(start.x, BASE_Y, floor_z)}">
  <joint name="base_x" type="slide" axis="1 0 0" damping="5"/>
  <joint name="base_y" type="slide" axis="0 1 0" damping="5"/>
  <joint name="base_yaw" type="hinge" axis="0 0 1" damping="2"/>
  <geom name="base_box" type="box" size="0.17 0.16 0.09" pos="0 -0.05 0.1" rgba="0.15 0.15 0.16 1"
        mass="20" contype="0" conaffinity="0"/>
  <geom name="mast" type="box" size="0.035 0.025 0.6" pos="0 0.09 0.78" rgba="0.2 0.2 0.21 1"
        mass="2" contype="0" conaffinity="0"/>
  <body name="carriage" pos="0 0.09 0" gravcomp="1">
    <joint name="lift" type="slide" axis="0 0 1" range="0 {LIFT_MAX}" limited="true" armature="2"/>
    <geom name="carriage_box" type="box" size="0.06 0.05 0.05" pos="0 0 0" rgba="0.18 0.18 0.19 1"
          mass="1.5" contype="0" conaffinity="0"/>
    <geom name="arm_sleeve" type="box" size="0.02 0.14 0.02" pos="0 0.1 0" rgba="0.25 0.25 0.27 1"
          mass="0.5" contype="0" conaffinity="0"/>
    <body name="arm" pos="0 0 0" gravcomp="1">
      <joint name="arm" type="slide" axis="0 1 0" range="0 {ARM_MAX}" limited="true" armature="1"/>
      <geom name="arm_inner" type="box" size="0.016 0.13 0.016"
            pos="0 {ARM_OFFSET - 0.09 - 0.13:.5g} 0"
            rgba="0.3 0.3 0.32 1" mass="0.6" contype="0" conaffinity="0"/>
      <body name="wrist" pos="0 {ARM_OFFSET - 0.09:.6g} 0" gravcomp="1">
        <joint name="wrist_yaw" type="hinge" axis="0 0 1" range="-1.75 4.0" limited="true"
               armature="0.01"/>
        <geom name="wrist_box" type="cylinder" size="0.018 0.025" pos="0 0 -0.02"
              rgba="0.2 0.2 0.22 1"
              mass="0.15" contype="0" conaffinity="0"/>
        <body name="palm" pos="0 0 {-WRIST_DROP:.6g}" gravcomp="1">
          <site name="palm_site" pos="0 0 0" size="0.003"/>
          {grip_bodies}
        </body>
      </body>
    </body>
  </body>
</body>"""


def _objects_xml(scene: Scene, info: ModelInfo) -> tuple[list[str], list[str]]:
    """(object bodies, their contact pairs with the surfaces and the gripper's contact geoms);
    records each object's body, geoms and rest height in ``info``."""
    pairs = []
    obj_xml = []
    for p in scene.objects:
        spec = p.spec
        geoms = object_geoms(spec)
        body = f"obj_{p.name}"
        rest_z = spec.height / 2 + 0.0002
        info.object_bodies[p.name] = body
        info.object_rest_z[p.name] = spec.height / 2
        gnames = []
        parts = [
            f'<body name="{body}" pos="{_f(p.x, p.y, rest_z)}" euler="0 0 {p.yaw:.6g}">',
            f'<freejoint name="{body}_free"/>',
        ]
        for j, g in enumerate(geoms):
            gname = f"{body}_g{j}"
            gnames.append(gname)
            rgba = g.rgba or spec.rgba
            parts.append(
                f'<geom name="{gname}" type="{g.type}" size="{_f(*g.size)}" pos="{_f(*g.pos)}" '
                f'quat="{_f(*g.quat)}" rgba="{_f(*rgba)}" mass="{spec.mass * g.mass_fraction:.6g}" '
                f'contype="{BIT_OBJECT}" conaffinity="{BIT_OBJECT | BIT_LINK}" condim="4" '
                f'friction="{spec.friction} 0.01 0.0005" {OBJ_SOFT}/>'
            )
        parts.append("</body>")
        obj_xml.append("\n".join(parts))
        info.object_geoms[p.name] = gnames
        for gname in gnames:
            for s in info.surface_geoms:
                pairs.append(
                    f'<pair geom1="{gname}" geom2="{s}" condim="{6 if spec.rolls else 4}" '
                    f'friction="{_f(spec.friction, spec.friction, 0.005, ROLLING, ROLLING)}" '
                    'solref="0.004 1" solimp="0.95 0.99 0.0005"/>'
                )
            for t in info.contact_geoms:
                pairs.append(
                    f'<pair geom1="{t}" geom2="{gname}" condim="4" '
                    f'friction="1.1 1.1 0.01 0.001 0.001" {GRIP_SOFT}/>'
                )
    return obj_xml, pairs


def _tip_pairs_xml(scene: Scene, info: ModelInfo) -> list[str]:
    """The gripper's contact geoms against each surface, with the imperfections' friction;
    records the pair names in ``info``."""
    imp = scene.imperfections
    mu = imp.static_friction if imp.stick_slip else (imp.static_friction + imp.kinetic_friction) / 2
    soft = (
        ("0.006 1", "0.9 0.97 0.002")
        if scene.gripper == "tendon"
        else ("0.008 1", "0.9 0.97 0.003")
    )
    pairs = []
    for t in info.contact_geoms:
        for s in info.surface_geoms:
            name = f"pair_{t}_{s}"
            info.tip_pairs.append(name)
            pairs.append(
                f'<pair name="{name}" geom1="{t}" geom2="{s}" condim="4" '
                f'friction="{_f(mu, mu, 0.01, 0.001, 0.001)}" '
                f'solref="{soft[0]}" solimp="{soft[1]}"/>'
            )
    return pairs


def build_mjcf(scene: Scene) -> tuple[str, ModelInfo]:
    """The MJCF text of ``scene`` and the names the world uses."""
    info = ModelInfo(gripper=scene.gripper)
    z_table = -SENSOR_THICKNESS if scene.sensor else 0.0
    floor_z = z_table - TABLE_HEIGHT
    info.floor_z = floor_z
    n_sub = max(1, round(1.0 / (scene.control_rate * scene.timestep)))
    dt = 1.0 / (scene.control_rate * n_sub)

    grip_bodies, grip_tendons, grip_acts = gripper_xml(scene.gripper, info)
    lift0, arm0 = _start_pose(scene, info, floor_z)
    assets = _assets_xml(scene)
    world = _table_xml(scene, info, z_table, floor_z) + _lights_cameras_xml(scene, info)
    robot = _robot_xml(scene, floor_z, grip_bodies)
    obj_xml, pairs = _objects_xml(scene, info)
    pairs += _tip_pairs_xml(scene, info)

    kp_lift, kp_arm, kp_base = 20000.0, 15000.0, 40000.0
    xml = f"""<mujoco model="vpec_sim_{scene.gripper}">
<compiler angle="radian" autolimits="true"/>
<option timestep="{dt:.8g}" integrator="implicitfast" cone="elliptic" impratio="10"
        noslip_iterations="{NOSLIP_ITERATIONS}" gravity="0 0 -9.81"/>
<size memory="20M"/>
<visual>
  <global offwidth="1920" offheight="1200"/>
  <quality shadowsize="512" offsamples="0"/>
  <headlight ambient="0.32 0.32 0.32" diffuse="0.12 0.12 0.12" specular="0 0 0"/>
  <map znear="0.02" zfar="8"/>
</visual>
<asset>
{chr(10).join(assets)}
</asset>
<worldbody>
{chr(10).join(world)}
{robot}
{chr(10).join(obj_xml)}
</worldbody>
<contact>
{chr(10).join(pairs)}
</contact>
{f"<tendon>{grip_tendons}</tendon>" if grip_tendons else ""}
<actuator>
  <position name="base_x" joint="base_x" kp="{kp_base}" kv="3000" forcerange="-150 150"/>
  <position name="base_y" joint="base_y" kp="{kp_base}" kv="3000" forcerange="-150 150"/>
  <position name="base_yaw" joint="base_yaw" kp="3000" kv="300" forcerange="-60 60"/>
  <position name="lift" joint="lift" kp="{kp_lift}" kv="400" forcerange="-45 45"/>
  <position name="arm" joint="arm" kp="{kp_arm}" kv="300" forcerange="-40 40"/>
  <position name="wrist_yaw" joint="wrist_yaw" kp="40" kv="1.2" forcerange="-1.5 1.5"/>
  {grip_acts}
</actuator>
</mujoco>"""
    info.start = {"lift": lift0, "arm": arm0, "wrist_yaw": scene.robot.wrist_yaw}
    return xml, info
