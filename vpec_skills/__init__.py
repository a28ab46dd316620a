"""vpec-skills: visual pressure estimation and control for soft robotic grippers."""

from vpec_skills.errors import (
    CameraError,
    CheckpointError,
    DriverError,
    DriverFault,
    EffortLimitError,
    EstimatorError,
    InvalidInputError,
    PluginError,
    PluginInterfaceError,
    PluginLoadError,
    PluginNotFoundError,
    SafetyStop,
    VpecError,
)
from vpec_skills.interfaces import (
    Camera,
    DatasetSource,
    GroundTruthSource,
    ObjectDetector,
    PressureEstimator,
    PressureSensor,
    RobotDriver,
)
from vpec_skills.registry import (
    list_plugins,
    load_camera,
    load_dataset,
    load_detector,
    load_driver,
    load_estimator,
    load_sensor,
)
from vpec_skills.types import (
    CameraIntrinsics,
    Detection,
    Frame,
    GroundTruth,
    PressureImage,
    PressureState,
    RobotState,
    SensorFrame,
    Track,
)

__version__ = "0.1.0"

_LAZY_SKILLS = ("GraspSmallObject", "MakeContact", "SkillContext", "SkillResult", "Status",
                "TracePath")


def __getattr__(name: str) -> object:
    """Import the skills on first use, so ``import vpec_skills`` stays light."""
    if name in _LAZY_SKILLS:
        import vpec_skills.skills as _skills

        return getattr(_skills, name)
    raise AttributeError(f"module 'vpec_skills' has no attribute {name!r}")

__all__ = [
    "Camera",
    "CameraError",
    "CameraIntrinsics",
    "CheckpointError",
    "DatasetSource",
    "Detection",
    "DriverError",
    "DriverFault",
    "EffortLimitError",
    "EstimatorError",
    "Frame",
    "GroundTruth",
    "GroundTruthSource",
    "InvalidInputError",
    "ObjectDetector",
    "PluginError",
    "PluginInterfaceError",
    "PluginLoadError",
    "PluginNotFoundError",
    "PressureEstimator",
    "PressureImage",
    "PressureSensor",
    "PressureState",
    "RobotDriver",
    "RobotState",
    "SafetyStop",
    "SensorFrame",
    "Track",
    "VpecError",
    "list_plugins",
    "load_camera",
    "load_dataset",
    "load_detector",
    "load_driver",
    "load_estimator",
    "load_sensor",
]
