"""Scene files: a whole simulated setup (gripper, sensor, table, objects, cameras, lights,
imperfections, seed) as YAML, with built-in presets for the paper's setups.

A scene is loaded from a preset name, a YAML path or a dict; unknown keys and bad values raise
:class:`~vpec_skills.errors.InvalidInputError` naming the key, so a typo never passes silently.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from vpec_sim.objects import ObjectSpec, object_spec
from vpec_skills.errors import InvalidInputError
from vpec_skills.faults import parse_faults
from vpec_skills.types import GRIPPERS

SCENES_DIR = Path(__file__).with_name("scenes")
SENSOR_ROWS = 105
SENSOR_COLS = 185
SENSOR_PITCH = 0.00125
SENSOR_W = SENSOR_COLS * SENSOR_PITCH
SENSOR_H = SENSOR_ROWS * SENSOR_PITCH
LIGHTINGS = ("both", "left", "right")
TEXTURES = ("plain", "wood", "checker", "noise", "patterned")
SENSOR_LOOKS = ("pad", "table")
CUES = ("contact", "mechanical")
"""What drives the tendon lips (:attr:`Scene.cues`, :mod:`vpec_sim.visuals`)."""


@dataclass(frozen=True)
class Placement:
    """An object in the scene: what it is and where it lies (surface frame, m and rad)."""

    name: str
    spec: ObjectSpec
    x: float
    y: float
    yaw: float = 0.0


@dataclass(frozen=True)
class CameraSpec:
    """A camera: position (surface frame, m), the point it looks at, vertical field of view."""

    name: str
    pos: tuple[float, float, float]
    target: tuple[float, float, float]
    fovy: float = 34.0


@dataclass(frozen=True)
class Imperfections:
    """Switchable non-idealities with realistic defaults.

    carpet: each base move's true distance is off by a relative scale error (sigma) and additive
    noise, plus a sideways drift; odometry does not see it.
    stick_slip: fingertip-surface friction is ``static`` while a tip is stuck and drops to
    ``kinetic`` once it slides faster than ``slip_speed`` (m/s).
    backlash: dead band (m or rad) between motor and joint when a joint reverses.
    """

    carpet: bool = True
    carpet_scale_sigma: float = 0.04
    carpet_noise_sigma: float = 0.0015
    carpet_lateral_sigma: float = 0.002
    stick_slip: bool = True
    static_friction: float = 0.75
    kinetic_friction: float = 0.5
    slip_speed: float = 0.004
    backlash: bool = True
    backlash_lift: float = 0.0008
    backlash_arm: float = 0.0012
    backlash_wrist_yaw: float = 0.01

    @staticmethod
    def off() -> Imperfections:
        """No imperfections at all (ideal robot, Coulomb friction)."""
        return Imperfections(carpet=False, stick_slip=False, backlash=False)


@dataclass(frozen=True)
class RobotStart:
    """Where the gripper starts: above surface point (x, y) at ``height`` (m, tip bottom to
    surface), with wrist yaw and gripper aperture."""

    x: float = SENSOR_W / 2
    y: float = SENSOR_H / 2
    height: float = 0.04
    wrist_yaw: float = 0.0
    gripper: float = 0.04


@dataclass(frozen=True)
class Scene:
    """Everything that defines a simulated setup."""

    name: str = "custom"
    gripper: str = "tendon"
    sensor: bool = True
    sensor_look: str = "pad"
    """How the sensor is drawn: ``pad`` (the Sensel Morph's dark pad) or ``table`` (under the
    table's own material, like a pressure mat under a tablecloth: pressure truth on a surface
    that looks like the robot experiments' table)."""
    seed: int = 0
    control_rate: float = 30.0
    timestep: float = 0.002
    table_color: tuple[float, float, float] = (0.86, 0.86, 0.84)
    table_texture: str = "noise"
    table_gloss: float = 0.0
    """How glossy the table's top is, 0 (matte, the default look) to 1 (a varnished top: a
    tight highlight and a faint reflection)."""
    table_friction: float = 0.5
    lighting: str = "both"
    cameras: tuple[CameraSpec, ...] = ()
    objects: tuple[Placement, ...] = ()
    markers: tuple[tuple[float, float], ...] = ()
    robot: RobotStart = field(default_factory=RobotStart)
    imperfections: Imperfections = field(default_factory=Imperfections)
    cues: str = "contact"
    """What drives the tendon cups' lips: ``contact`` (the default, what the bundled tendon model
    was trained on: each cup's true contact force) or ``mechanical`` (its finger's distal
    flexure). Every other cue is mechanical either way: the pneumatic tips squash on their
    axial springs, the bellows swell with inflation."""
    faults: tuple[dict[str, Any], ...] = ()
    """Injected faults (``vpec_skills.faults.FaultSpec`` entries), applied by whoever runs a
    skill in this scene through :func:`vpec_skills.faults.wrap_faults`."""

    def with_overrides(self, **kw: Any) -> Scene:
        """A copy with top-level scene keys replaced (validated like a scene file)."""
        doc = scene_to_dict(self)
        doc.update(kw)
        return scene_from_dict(doc, where="overrides")


def rig_cameras() -> tuple[CameraSpec, ...]:
    """Four cameras around the sensor, like the paper's capture cage (two each side, high)."""
    cx, cy = SENSOR_W / 2, SENSOR_H / 2
    target = (cx, cy, 0.0)
    out = []
    for i, (az_deg, dist, height) in enumerate(
        [(140.0, 0.40, 0.36), (40.0, 0.42, 0.34), (215.0, 0.44, 0.40), (-35.0, 0.45, 0.42)]
    ):
        az = math.radians(az_deg)
        pos = (cx + dist * math.cos(az), cy + dist * math.sin(az), height)
        out.append(CameraSpec(f"cam{i}", pos, target, 30.0))
    return tuple(out)


_TOP_KEYS = {
    "name",
    "gripper",
    "sensor",
    "sensor_look",
    "seed",
    "control_rate",
    "timestep",
    "table",
    "lighting",
    "cameras",
    "objects",
    "markers",
    "robot",
    "imperfections",
    "description",
    "faults",
    "cues",
}
_TABLE_KEYS = {"color", "texture", "friction", "gloss"}
_ROBOT_KEYS = {"x", "y", "height", "wrist_yaw", "gripper"}
_OBJ_KEYS = {"kind", "name", "x", "y", "yaw", "spec"}
_CAM_KEYS = {"name", "pos", "target", "fovy"}
_IMP_KEYS = {
    "carpet": {
        "enabled": "carpet",
        "scale_sigma": "carpet_scale_sigma",
        "noise_sigma": "carpet_noise_sigma",
        "lateral_sigma": "carpet_lateral_sigma",
    },
    "stick_slip": {
        "enabled": "stick_slip",
        "static": "static_friction",
        "kinetic": "kinetic_friction",
        "slip_speed": "slip_speed",
    },
    "backlash": {
        "enabled": "backlash",
        "lift": "backlash_lift",
        "arm": "backlash_arm",
        "wrist_yaw": "backlash_wrist_yaw",
    },
}


def _check_keys(doc: Any, allowed: set[str], where: str) -> dict[str, Any]:
    if not isinstance(doc, dict):
        raise InvalidInputError(f"{where}: expected a mapping, got {type(doc).__name__}")
    bad = sorted(set(doc) - allowed)
    if bad:
        raise InvalidInputError(
            f"{where}: unknown key(s) {', '.join(map(repr, bad))}; "
            f"allowed: {', '.join(sorted(allowed))}"
        )
    return doc


def _num(v: Any, where: str, lo: float = -math.inf, hi: float = math.inf) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise InvalidInputError(f"{where}: expected a number, got {v!r}")
    if not (lo <= float(v) <= hi):
        raise InvalidInputError(f"{where}: {v!r} is outside [{lo}, {hi}]")
    return float(v)


def _vec(v: Any, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise InvalidInputError(f"{where}: expected a list of {n} numbers, got {v!r}")
    return tuple(_num(x, f"{where}[{i}]") for i, x in enumerate(v))


def _choice(v: Any, options: tuple[str, ...], where: str) -> str:
    if v not in options:
        raise InvalidInputError(f"{where}: {v!r} is not one of {', '.join(options)}")
    return str(v)


def _bool(v: Any, where: str) -> bool:
    if not isinstance(v, bool):
        raise InvalidInputError(f"{where}: expected true or false, got {v!r}")
    return v


def _gripper(v: Any, where: str) -> dict[str, Any]:
    if v not in GRIPPERS:
        raise InvalidInputError(
            f"{where}: unknown gripper {v!r}; grippers: {', '.join(GRIPPERS)}"
        )
    return {"gripper": v}


def _seed(v: Any, where: str) -> dict[str, Any]:
    if isinstance(v, bool) or not isinstance(v, int):
        raise InvalidInputError(f"{where}: expected an integer, got {v!r}")
    return {"seed": v}


def _table(v: Any, where: str) -> dict[str, Any]:
    t = _check_keys(v, _TABLE_KEYS, where)
    kw: dict[str, Any] = {}
    if "color" in t:
        kw["table_color"] = _vec(t["color"], 3, f"{where}.color")
    if "texture" in t:
        kw["table_texture"] = _choice(t["texture"], TEXTURES, f"{where}.texture")
    if "gloss" in t:
        kw["table_gloss"] = _num(t["gloss"], f"{where}.gloss", 0.0, 1.0)
    if "friction" in t:
        kw["table_friction"] = _num(t["friction"], f"{where}.friction", 0.01, 3.0)
    return kw


def _robot(v: Any, where: str) -> dict[str, Any]:
    r = _check_keys(v, _ROBOT_KEYS, where)
    return {"robot": RobotStart(**{k: _num(x, f"{where}.{k}") for k, x in r.items()})}


def _camera(c: Any, i: int, where: str) -> CameraSpec:
    c = _check_keys(c, _CAM_KEYS, where)
    for req in ("pos", "target"):
        if req not in c:
            raise InvalidInputError(f"{where}: missing key {req!r}")
    return CameraSpec(
        str(c.get("name", f"cam{i}")),
        _vec(c["pos"], 3, f"{where}.pos"),  # type: ignore[arg-type]
        _vec(c["target"], 3, f"{where}.target"),  # type: ignore[arg-type]
        _num(c.get("fovy", 36.0), f"{where}.fovy", 5.0, 120.0),
    )


def _cameras(v: Any, where: str) -> dict[str, Any]:
    if v == "rig":
        return {"cameras": rig_cameras()}
    if not isinstance(v, list) or not v:
        raise InvalidInputError(f"{where}: expected 'rig' or a list of cameras")
    return {"cameras": tuple(_camera(c, i, f"{where}[{i}]") for i, c in enumerate(v))}


def _placement(o: Any, i: int, where: str, names: set[str]) -> Placement:
    """One placed object; its name is made unique among ``names`` (and added to them)."""
    o = _check_keys(o, _OBJ_KEYS, where)
    if "kind" not in o and "spec" not in o:
        raise InvalidInputError(f"{where}: needs 'kind' (a catalogue name) or 'spec'")
    try:
        spec = object_spec(o.get("kind"), o.get("spec"))
    except InvalidInputError as exc:
        raise InvalidInputError(f"{where}: {exc}") from None
    name = str(o.get("name", spec.kind))
    if name in names:
        name = f"{name}_{i}"
    names.add(name)
    return Placement(
        name,
        spec,
        _num(o.get("x", SENSOR_W / 2), f"{where}.x", -0.5, 0.8),
        _num(o.get("y", SENSOR_H / 2), f"{where}.y", -0.5, 0.6),
        _num(o.get("yaw", 0.0), f"{where}.yaw"),
    )


def _objects(v: Any, where: str) -> dict[str, Any]:
    if not isinstance(v, list):
        raise InvalidInputError(f"{where}: expected a list")
    names: set[str] = set()
    return {"objects": tuple(_placement(o, i, f"{where}[{i}]", names) for i, o in enumerate(v))}


def _markers(v: Any, where: str) -> dict[str, Any]:
    if not isinstance(v, list):
        raise InvalidInputError(f"{where}: expected a list of [x, y]")
    return {"markers": tuple(_vec(p, 2, f"{where}[{i}]") for i, p in enumerate(v))}


def _imperfections(v: Any, where: str) -> dict[str, Any]:
    if v is False or v == "off":
        return {"imperfections": Imperfections.off()}
    if v is True or v == "on":
        return {"imperfections": Imperfections()}
    imp = _check_keys(v, set(_IMP_KEYS), where)
    ik: dict[str, Any] = {}
    for group, val in imp.items():
        gw = f"{where}.{group}"
        if isinstance(val, bool):
            ik[_IMP_KEYS[group]["enabled"]] = val
            continue
        val = _check_keys(val, set(_IMP_KEYS[group]), gw)
        for k, x in val.items():
            attr = _IMP_KEYS[group][k]
            ik[attr] = _bool(x, f"{gw}.{k}") if k == "enabled" else _num(x, f"{gw}.{k}", 0)
    return {"imperfections": Imperfections(**ik)}


def _faults(v: Any, where: str) -> dict[str, Any]:
    if not isinstance(v, list) or not all(isinstance(f, dict) for f in v):
        raise InvalidInputError(f"{where}: expected a list of fault mappings")
    for i, f in enumerate(v):
        try:
            parse_faults([f])
        except (InvalidInputError, TypeError, ValueError) as exc:
            raise InvalidInputError(f"{where}[{i}]: {exc}") from None
    return {"faults": tuple(dict(f) for f in v)}


_SECTIONS: tuple[tuple[str, Callable[[Any, str], dict[str, Any]]], ...] = (
    ("name", lambda v, w: {"name": str(v)}),
    ("gripper", _gripper),
    ("sensor", lambda v, w: {"sensor": _bool(v, w)}),
    ("sensor_look", lambda v, w: {"sensor_look": _choice(v, SENSOR_LOOKS, w)}),
    ("seed", _seed),
    ("control_rate", lambda v, w: {"control_rate": _num(v, w, 1.0, 1000.0)}),
    ("timestep", lambda v, w: {"timestep": _num(v, w, 1e-4, 0.005)}),
    ("lighting", lambda v, w: {"lighting": _choice(v, LIGHTINGS, w)}),
    ("table", _table),
    ("robot", _robot),
    ("cameras", _cameras),
    ("objects", _objects),
    ("markers", _markers),
    ("imperfections", _imperfections),
    ("faults", _faults),
    ("cues", lambda v, w: {"cues": _choice(v, CUES, w)}),
)
"""Each top-level key of a scene document, in the order checked, and what reads it: the
value and its place in the document in, :class:`Scene` keywords out."""


def scene_from_dict(doc: dict[str, Any], where: str = "scene") -> Scene:
    """Validate a scene document and build the :class:`Scene`."""
    doc = _check_keys(doc, _TOP_KEYS, where)
    kw: dict[str, Any] = {}
    for key, read in _SECTIONS:
        if key in doc:
            kw.update(read(doc[key], f"{where}.{key}"))
    scene = Scene(**kw)
    if not scene.cameras:
        scene = Scene(**{**scene.__dict__, "cameras": rig_cameras()})
    imp_ = scene.imperfections
    if imp_.stick_slip and imp_.kinetic_friction > imp_.static_friction:
        raise InvalidInputError(
            f"{where}.imperfections.stick_slip: kinetic friction must not exceed static friction"
        )
    return scene


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    """The scene as a YAML-ready document (round-trips through :func:`scene_from_dict`)."""
    imp = scene.imperfections
    return {
        "name": scene.name,
        "gripper": scene.gripper,
        "sensor": scene.sensor,
        "sensor_look": scene.sensor_look,
        "seed": scene.seed,
        "control_rate": scene.control_rate,
        "timestep": scene.timestep,
        "table": {
            "color": list(scene.table_color),
            "texture": scene.table_texture,
            "gloss": scene.table_gloss,
            "friction": scene.table_friction,
        },
        "lighting": scene.lighting,
        "cameras": [
            {"name": c.name, "pos": list(c.pos), "target": list(c.target), "fovy": c.fovy}
            for c in scene.cameras
        ],
        "objects": [
            {
                "name": p.name,
                "spec": {
                    k: (list(v) if isinstance(v, tuple) else v) for k, v in p.spec.__dict__.items()
                },
                "x": p.x,
                "y": p.y,
                "yaw": p.yaw,
            }
            for p in scene.objects
        ],
        "markers": [list(m) for m in scene.markers],
        "robot": dict(scene.robot.__dict__),
        "imperfections": {
            group: {k: getattr(imp, attr) for k, attr in keys.items()}
            for group, keys in _IMP_KEYS.items()
        },
        "faults": [dict(f) for f in scene.faults],
        "cues": scene.cues,
    }


def presets() -> list[str]:
    """Names of the built-in scene presets."""
    return sorted(p.stem for p in SCENES_DIR.glob("*.yaml"))


def load_scene(scene: str | Path | dict[str, Any] | Scene | None = None) -> Scene:
    """A scene from a preset name, a YAML file path, a dict, or a Scene (None = tendon_sensor)."""
    if scene is None:
        scene = "tendon_sensor"
    if isinstance(scene, Scene):
        return scene
    if isinstance(scene, dict):
        return scene_from_dict(copy.deepcopy(scene))
    path = Path(scene)
    if path.suffix not in (".yaml", ".yml"):
        preset = SCENES_DIR / f"{scene}.yaml"
        if not preset.exists():
            raise InvalidInputError(
                f"no scene preset named {str(scene)!r} and no such YAML file; "
                f"presets: {', '.join(presets())}"
            )
        path = preset
    if not path.exists():
        raise InvalidInputError(f"scene file {str(path)!r} does not exist")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise InvalidInputError(f"scene file {str(path)!r} is not valid YAML: {exc}") from None
    if doc is None:
        doc = {}
    doc = _check_keys(doc, _TOP_KEYS, str(path))
    doc.setdefault("name", path.stem)
    return scene_from_dict(doc, where=path.name)
