"""Stretch gripper percent <-> fingertip aperture (m).

stretch_body commands the gripper in a unit-less percent: -100 is fully closed (squeezing),
0 is the fingertips just touching, and fully open is about +54 on RE1/RE2 and about +178 on SE3
(``StretchGripper.pct_max_open``). The driver API speaks aperture in metres, so a model maps
between them. stretch_body's own ``GripperConversion`` is linear: 0 % is 0 m, ``open_robotis``
percent is ``open_aperture_m`` (70 % -> 0.09 m in its nominal parameters). Negative apertures
mean squeezing past touching (negative percent), on the same line, down to -100 %.

The real relation is not linear (the fingers swing on an arc and the compliant tips bend), so
measure your gripper: open it to a few percent values, measure the tip gap with calipers, and
pass a custom model (``GripperModel(open_pct=..., open_aperture_m=..., max_open_pct=...)``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from vpec_skills.errors import InvalidInputError


@dataclass(frozen=True)
class GripperModel:
    """A linear map between gripper percent and aperture (m), clipped to the gripper's range.

    Attributes:
        name: a label for logs and docs.
        open_pct: a reference opening in percent ...
        open_aperture_m: ... and the tip aperture (m) measured there.
        max_open_pct: the widest command the gripper accepts (its ``pct_max_open``).
        min_pct: the strongest squeeze (-100 on every Stretch gripper).
    """

    name: str
    open_pct: float
    open_aperture_m: float
    max_open_pct: float
    min_pct: float = -100.0

    def __post_init__(self) -> None:
        if self.open_pct <= 0 or self.open_aperture_m <= 0:
            raise InvalidInputError(
                f"gripper model {self.name!r}: open_pct and open_aperture_m must be > 0, got "
                f"{self.open_pct} and {self.open_aperture_m}"
            )
        if not self.min_pct < 0 < self.max_open_pct:
            raise InvalidInputError(
                f"gripper model {self.name!r}: need min_pct < 0 < max_open_pct, got "
                f"{self.min_pct}, {self.max_open_pct}"
            )

    @property
    def m_per_pct(self) -> float:
        """Aperture change (m) per percent."""
        return self.open_aperture_m / self.open_pct

    def pct_to_aperture(self, pct: float) -> float:
        """Aperture (m) at gripper position ``pct``; negative while squeezing."""
        return float(pct) * self.m_per_pct

    def aperture_to_pct(self, aperture_m: float) -> float:
        """The gripper percent for ``aperture_m``, clipped to [min_pct, max_open_pct]."""
        pct = float(aperture_m) / self.m_per_pct
        return min(max(pct, self.min_pct), self.max_open_pct)

    def limits(self) -> tuple[float, float]:
        """The aperture range (m) the gripper can be commanded to."""
        return self.pct_to_aperture(self.min_pct), self.pct_to_aperture(self.max_open_pct)


GRIPPER_MODELS: dict[str, GripperModel] = {
    "re2": GripperModel("re2", open_pct=70.0, open_aperture_m=0.09, max_open_pct=54.0),
    "se3": GripperModel("se3", open_pct=70.0, open_aperture_m=0.09, max_open_pct=178.0),
}
GRIPPER_MODELS["re1"] = GRIPPER_MODELS["re2"]


def model_for_robot(model_name: str) -> GripperModel:
    """The preset for stretch_body's ``robot.params['model_name']`` (RE1V0, RE2V0, SE3, ...)."""
    name = model_name.upper()
    if name.startswith(("RE1", "RE2")):
        return GRIPPER_MODELS["re2"]
    return GRIPPER_MODELS["se3"]


def gripper_model(spec: str | Mapping[str, Any] | GripperModel) -> GripperModel:
    """Resolve a preset name ("re1", "re2", "se3"), a mapping of GripperModel fields, or a model."""
    if isinstance(spec, GripperModel):
        return spec
    if isinstance(spec, Mapping):
        fields = {"name": "custom", **spec}
        try:
            return GripperModel(**fields)
        except TypeError as exc:
            raise InvalidInputError(f"bad gripper model {dict(spec)!r}: {exc}") from None
    key = str(spec).lower()
    if key not in GRIPPER_MODELS:
        raise InvalidInputError(
            f"unknown gripper model {spec!r}; presets: {', '.join(sorted(GRIPPER_MODELS))}, "
            "'auto' (from the robot's model_name), 'stretch_body' (the robot's own "
            "gripper_conversion parameters) or a mapping of GripperModel fields"
        )
    return GRIPPER_MODELS[key]
