"""Objects the world can hold: the 11 of the paper's Table II, distractors, and user specs.

Sizes are the paper's L x W x H (metres); masses and colours are plausible guesses. Every object
is a free body with one or more primitive geoms, resting on the surface under gravity.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from vpec_skills.errors import InvalidInputError

SHAPES = ("box", "cylinder", "capsule", "ellipsoid", "sphere", "screw", "clip")


@dataclass(frozen=True)
class ObjectSpec:
    """What an object is: its shape, size, mass, colour and friction.

    Attributes:
        kind: catalogue name ("penny") or a user's own name.
        shape: one of :data:`SHAPES`; long shapes (capsule, lying cylinder) lie along x.
        size: (L, W, H) in metres, the paper's dimensions.
        mass: kg.
        rgba: colour.
        friction: sliding friction against the surface.
        lying: for cylinders, whether the axis is horizontal (an AA battery) or vertical (a coin).
    """

    kind: str
    shape: str
    size: tuple[float, float, float]
    mass: float
    rgba: tuple[float, float, float, float]
    friction: float = 0.4
    lying: bool = False
    distractor: bool = False

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise InvalidInputError(
                f"object {self.kind!r}: unknown shape {self.shape!r}; shapes: {', '.join(SHAPES)}"
            )
        if len(self.size) != 3 or any(not (0 < s < 1.0) for s in self.size):
            raise InvalidInputError(
                f"object {self.kind!r}: size must be 3 lengths in metres in (0, 1), got {self.size}"
            )
        if not (0 < self.mass < 10):
            raise InvalidInputError(f"object {self.kind!r}: mass must be in (0, 10) kg")
        if len(self.rgba) != 4:
            raise InvalidInputError(f"object {self.kind!r}: rgba must have 4 values")

    @property
    def height(self) -> float:
        """Height (m) of the object resting on the surface."""
        return self.size[2]

    @property
    def rolls(self) -> bool:
        """Whether it can roll on the surface (a lying cylinder, a capsule, a screw, a ball):
        its contact with the surface then resists rolling, as a real one's does."""
        return self.shape in ("capsule", "screw", "sphere", "ellipsoid") or (
            self.shape == "cylinder" and self.lying)


def _mm(x: float, y: float, z: float) -> tuple[float, float, float]:
    return x / 1000.0, y / 1000.0, z / 1000.0


CATALOGUE: dict[str, ObjectSpec] = {
    "washer": ObjectSpec("washer", "cylinder", _mm(10, 10, 1), 0.0004, (0.72, 0.72, 0.75, 1), 0.35),
    "small_green_pill": ObjectSpec(
        "small_green_pill", "capsule", _mm(10, 6, 6), 0.00025, (0.2, 0.7, 0.25, 1), 0.4
    ),
    "large_pill": ObjectSpec(
        "large_pill", "capsule", _mm(21, 8, 8), 0.0012, (0.95, 0.93, 0.85, 1), 0.4
    ),
    "microsd_card": ObjectSpec(
        "microsd_card", "box", _mm(15, 11, 1), 0.0004, (0.08, 0.08, 0.1, 1), 0.35
    ),
    "cable_segment": ObjectSpec(
        "cable_segment", "capsule", _mm(82, 4, 4), 0.003, (0.1, 0.1, 0.12, 1), 0.5
    ),
    "penny": ObjectSpec("penny", "cylinder", _mm(19, 19, 1.5), 0.0025, (0.72, 0.45, 0.2, 1), 0.35),
    "bottle_cap": ObjectSpec(
        "bottle_cap", "cylinder", _mm(30, 30, 13), 0.002, (0.8, 0.1, 0.1, 1), 0.45
    ),
    "aa_battery": ObjectSpec(
        "aa_battery", "cylinder", _mm(50, 14, 14), 0.023, (0.15, 0.15, 0.15, 1), 0.35, lying=True
    ),
    "binder_clip": ObjectSpec("binder_clip", "clip", _mm(25, 24, 19), 0.005, (0.05, 0.05, 0.05, 1)),
    "screw": ObjectSpec("screw", "screw", _mm(32, 9, 9), 0.005, (0.6, 0.6, 0.62, 1), 0.35),
    "tape_roll": ObjectSpec("tape_roll", "cylinder", _mm(36, 36, 13), 0.01, (0.9, 0.88, 0.8, 1)),
}
"""The paper's Table II objects, by name."""

TABLE_II: tuple[str, ...] = tuple(CATALOGUE)

DISTRACTORS: dict[str, ObjectSpec] = {
    "distractor_block": ObjectSpec(
        "distractor_block", "box", _mm(30, 20, 15), 0.01, (0.2, 0.3, 0.8, 1), 0.5, distractor=True
    ),
    "distractor_ball": ObjectSpec(
        "distractor_ball",
        "sphere",
        _mm(20, 20, 20),
        0.004,
        (0.9, 0.7, 0.1, 1),
        0.5,
        distractor=True,
    ),
    "distractor_marker": ObjectSpec(
        "distractor_marker",
        "capsule",
        _mm(120, 12, 12),
        0.012,
        (0.1, 0.5, 0.5, 1),
        0.5,
        distractor=True,
    ),
}
"""Objects that are there only to confuse perception."""

_SPEC_KEYS = {"kind", "shape", "size", "mass", "rgba", "friction", "lying", "distractor"}


def object_spec(kind: str | None = None, spec: dict[str, Any] | None = None) -> ObjectSpec:
    """The catalogue entry ``kind``, optionally overridden or fully given by ``spec``.

    ``spec`` keys: shape, size (L, W, H in m), mass (kg), rgba, friction, lying, distractor.
    """
    base: dict[str, Any] = {}
    if kind is not None:
        known = CATALOGUE.get(kind) or DISTRACTORS.get(kind)
        if known is not None:
            base = dict(known.__dict__)
        elif not spec:
            names = ", ".join([*CATALOGUE, *DISTRACTORS])
            raise InvalidInputError(
                f"unknown object kind {kind!r}; known kinds: {names} (or give a 'spec')"
            )
    if spec:
        bad = set(spec) - _SPEC_KEYS
        if bad:
            raise InvalidInputError(
                f"object {kind!r}: unknown spec key(s) {', '.join(sorted(bad))}; "
                f"allowed: {', '.join(sorted(_SPEC_KEYS))}"
            )
        base.update(spec)
    base.setdefault("kind", kind or "object")
    for key in ("shape", "size", "mass"):
        if key not in base:
            raise InvalidInputError(f"object {kind!r}: spec needs {key!r}")
    base.setdefault("rgba", (0.5, 0.5, 0.5, 1.0))
    base["size"] = tuple(float(s) for s in base["size"])
    base["rgba"] = tuple(float(c) for c in base["rgba"])
    return ObjectSpec(**base)


@dataclass(frozen=True)
class ObjectGeom:
    """One MuJoCo geom of an object, in the object's body frame."""

    type: str
    size: tuple[float, ...]
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    mass_fraction: float = 1.0
    rgba: tuple[float, float, float, float] | None = None
    extra: dict[str, str] = field(default_factory=dict)


_ALONG_X = (0.70710678, 0.0, 0.70710678, 0.0)


def object_geoms(spec: ObjectSpec) -> list[ObjectGeom]:
    """Primitive geoms whose union has the spec's size, centred on the body origin."""
    L, W, H = spec.size
    if spec.shape == "box":
        return [ObjectGeom("box", (L / 2, W / 2, H / 2))]
    if spec.shape == "sphere":
        return [ObjectGeom("sphere", (H / 2,))]
    if spec.shape == "ellipsoid":
        return [ObjectGeom("ellipsoid", (L / 2, W / 2, H / 2))]
    if spec.shape == "cylinder":
        if spec.lying:
            return [ObjectGeom("cylinder", (H / 2, L / 2), quat=_ALONG_X)]
        return [ObjectGeom("cylinder", (max(L, W) / 2, H / 2))]
    if spec.shape == "capsule":
        r = H / 2
        half = max(L / 2 - r, 1e-4)
        return [ObjectGeom("capsule", (r, half), quat=_ALONG_X)]
    if spec.shape == "screw":
        head_len = min(0.004, L * 0.15)
        r_head = H / 2
        r_shaft = H * 0.22
        shaft_half = (L - head_len) / 2
        return [
            ObjectGeom(
                "cylinder",
                (r_head, head_len / 2),
                pos=(-L / 2 + head_len / 2, 0, 0),
                quat=_ALONG_X,
                mass_fraction=0.45,
            ),
            ObjectGeom(
                "cylinder",
                (r_shaft, shaft_half),
                pos=(-L / 2 + head_len + shaft_half, 0, -r_head + r_shaft),
                quat=_ALONG_X,
                mass_fraction=0.55,
            ),
        ]
    if spec.shape == "clip":
        base_h = H * 0.55
        return [
            ObjectGeom(
                "box",
                (L / 2, W / 2, base_h / 2),
                pos=(0, 0, -H / 2 + base_h / 2),
                mass_fraction=0.7,
            ),
            ObjectGeom(
                "box",
                (L / 2, W * 0.05, (H - base_h) / 2),
                pos=(0, W * 0.3, H / 2 - (H - base_h) / 2),
                mass_fraction=0.15,
                rgba=(0.75, 0.75, 0.78, 1),
            ),
            ObjectGeom(
                "box",
                (L / 2, W * 0.05, (H - base_h) / 2),
                pos=(0, -W * 0.3, H / 2 - (H - base_h) / 2),
                mass_fraction=0.15,
                rgba=(0.75, 0.75, 0.78, 1),
            ),
        ]
    raise InvalidInputError(f"object {spec.kind!r}: unknown shape {spec.shape!r}")
