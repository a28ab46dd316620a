"""The ``stretch`` driver: Hello Robot's Stretch through stretch_body, commanded in SI units."""

from vpec_stretch.driver import StretchDriver
from vpec_stretch.gripper import GRIPPER_MODELS, GripperModel, gripper_model

__all__ = ["GRIPPER_MODELS", "GripperModel", "StretchDriver", "gripper_model"]
