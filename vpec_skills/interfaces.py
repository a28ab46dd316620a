"""The abstract plugins: what a camera, estimator, driver, detector, pressure sensor or data
set source must do.

A plugin subclasses one of these and is registered under the matching entry-point namespace
(see :mod:`vpec_skills.registry`). Every resource is a context manager: ``with`` opens or
connects it and always closes it, stopping the robot first for drivers.
"""

from __future__ import annotations

import abc
import argparse
import json
import os
import threading
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, Protocol, Self, runtime_checkable

from vpec_skills.compliance import Compliance
from vpec_skills.errors import InvalidInputError, UnsupportedCommandError
from vpec_skills.force_calibration import ForceCalibration
from vpec_skills.types import (
    BoolArray,
    Detection,
    Frame,
    GroundTruth,
    Joint,
    PressureImage,
    RobotState,
    SensorFrame,
)


class _Resource:
    """Open/close lifecycle shared by every plugin that holds a resource."""

    def open(self) -> None:
        """Acquire the resource. Idempotent."""

    def close(self) -> None:
        """Release the resource. Idempotent and safe to call after a failure."""

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class Camera(_Resource, abc.ABC):
    """A source of RGB frames. ``read()`` blocks until the next frame (the control clock)."""

    name: str = "camera"

    @abc.abstractmethod
    def read(self) -> Frame:
        """Return the next frame; raise :class:`~vpec_skills.errors.CameraError` if none comes."""


class PressureEstimator(_Resource, abc.ABC):
    """Turns a frame into a :class:`PressureImage` aligned with it.

    An estimator that applies a force calibration (:mod:`vpec_skills.force_calibration`)
    holds it in :attr:`force_calibration`; ``vpec calibrate force`` sets it to None to read
    the raw estimate, and :meth:`save_force_calibration` to keep a new one.
    """

    gripper: str = "tendon"
    force_calibration: ForceCalibration | None = None

    def save_force_calibration(
        self, calibration: ForceCalibration, out: str | os.PathLike[str]
    ) -> Path:
        """Keep ``calibration`` for this estimator at ``out`` and return the path written.

        The default writes the calibration as JSON; an estimator with a model file writes a
        copy of the model that carries it.
        """
        path = Path(out)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"calibration": calibration.to_dict()}, indent=2) + "\n",
                        encoding="utf-8")
        return path

    @abc.abstractmethod
    def estimate(self, frame: Frame) -> PressureImage:
        """Estimate per-pixel pressure (Pa) for one frame."""

    def estimate_batch(self, frames: Sequence[Frame]) -> list[PressureImage]:
        """Estimate several frames; override to batch on an accelerator."""
        return [self.estimate(f) for f in frames]


class ObjectDetector(_Resource, abc.ABC):
    """Finds objects in a frame."""

    @abc.abstractmethod
    def detect(self, frame: Frame) -> list[Detection]:
        """Return detections, best first; an empty list when nothing is found."""

    def detect_beside(self, frame: Frame, robot: BoolArray) -> list[Detection]:
        """Detections with the robot's own pixels set aside: ``robot`` (H x W) is the gripper's
        silhouette from its kinematics (:mod:`vpec_skills.silhouette`); a detector that drops
        what touches the gripper should cut those pixels out instead, so an object whose image
        touches the fingertips' is still found. The default ignores ``robot``."""
        return self.detect(frame)

    def describe(self) -> str:
        """What the detector looks for and where, and why its last frame found nothing, in
        words: skills quote it when they find no object."""
        return type(self).__name__


class PressureSensor(_Resource, abc.ABC):
    """A planar pressure sensor lying on the surface (ground truth for data collection)."""

    @abc.abstractmethod
    def read(self) -> SensorFrame:
        """Return the latest sensor frame."""


class RobotDriver(_Resource, abc.ABC):
    """A robot with a soft gripper, commanded in SI units.

    Joints: ``lift`` (m), ``arm`` (m), ``base`` (m, translation along its heading),
    ``wrist_yaw`` (rad), ``gripper`` (fingertip aperture, m). Position commands do not block;
    they queue a motion the robot carries out while the caller keeps reading frames.
    Faults raise :class:`~vpec_skills.errors.DriverFault` subclasses.
    """

    def open(self) -> None:
        self.connect()

    def close(self) -> None:
        """Stop the robot and disconnect. Idempotent."""

    @abc.abstractmethod
    def connect(self) -> None:
        """Connect to the robot; raise a clear error when it is absent, not homed or run-stopped."""

    @abc.abstractmethod
    def state(self) -> RobotState:
        """The latest joint positions, efforts and faults."""

    @abc.abstractmethod
    def move_to(self, joint: Joint, value: float) -> None:
        """Command an absolute position for ``joint``."""

    @abc.abstractmethod
    def move_by(self, joint: Joint, delta: float) -> None:
        """Command a relative motion of ``joint``."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Stop every joint now. Must never raise for a connected or disconnected robot."""

    @abc.abstractmethod
    def joint_limits(self) -> dict[str, tuple[float, float]]:
        """Position limits per joint, in SI units."""

    @abc.abstractmethod
    def set_effort_limit(self, joint: Joint, fraction: float) -> None:
        """Trip a fault when ``joint``'s effort passes ``fraction`` (0..1] of its maximum."""

    @abc.abstractmethod
    def effort_limits(self) -> dict[str, float]:
        """The active effort limits, as fractions of each joint's maximum."""

    def max_efforts(self) -> dict[str, float]:
        """Each joint's full-scale effort (N for the lift), where the driver knows it.

        Skills use the lift's to make its guarded contact trip at their force ceiling; a driver
        that cannot say (the default: none) keeps the effort fractions it is given.
        """
        return {}

    def wait_call(self, thread: threading.Thread, returned: threading.Event,
                  timeout: float) -> bool:
        """How the skills' watchdog waits for one of this driver's commands, which runs on
        ``thread`` and sets ``returned`` once it has returned: True once it has, False when it
        counts as hung (:func:`~vpec_skills.skills.safety.call_with_timeout`). A robot's bus
        is judged by the wall clock, ``timeout`` seconds (the default). A lock-step simulation,
        whose calls hang only where a fault is injected, waits for the call instead, so that a
        call slow on a loaded machine is never taken for a hung one."""
        return returned.wait(timeout)

    effort_margin: float = 0.0
    """What the lift's effort carries besides the press (N): a Stretch reports commanded
    current, so the carriage's friction adds to it. Skills trip the guarded contact this far
    past their force ceiling and do not ask the effort to confirm a smaller press (default 0:
    an effort that is the press)."""

    def compliance(self) -> Compliance | None:
        """The mounted gripper unit's fingertip spring (a
        :class:`~vpec_skills.compliance.Compliance`), where the driver was given one; the fused
        force sense needs it (default: none)."""
        return None

    def surface_lift(self) -> float | None:
        """The lift position (m) at which the fingertips meet the working surface, as the
        camera's calibration gives it (a few millimetres off), where the driver knows it;
        skills then come down fast to just above it (default: unknown)."""
        return None

    def supports_velocity(self, joint: Joint) -> bool:
        """Whether :meth:`set_velocity` works on ``joint``."""
        return False

    def set_velocity(self, joint: Joint, velocity: float) -> None:
        """Command a velocity (m/s or rad/s) for ``joint``, where supported."""
        raise UnsupportedCommandError(f"{type(self).__name__} has no velocity mode for {joint!r}")

    @abc.abstractmethod
    def wait_until_idle(self, timeout: float) -> bool:
        """Block until queued motions finish; False if ``timeout`` (s) passed first."""


class DatasetSource(abc.ABC):
    """Records labelled sequences on demand: camera frames with their true pressure.

    An estimator plugin evaluates on these when no recorded data set is given (``vpec evaluate``
    draws fresh held-out frames from the ``sim`` source), without importing the plugin that
    makes them. The sequences are :mod:`vpec_skills.data.sequence` folders under
    ``root/<gripper>/``, all of them in the split file's test part.
    """

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Declare the flags that shape how the recorded frames look (none by default)."""
        return None

    def given_flags(self, args: argparse.Namespace) -> list[str]:
        """Those of :meth:`add_arguments`' flags given on the command line."""
        return []

    def options(self, args: argparse.Namespace) -> dict[str, Any]:
        """:meth:`record` keywords from :meth:`add_arguments`' flags, defaults filled in."""
        return {}

    def view_options(self, views: str, args: argparse.Namespace) -> dict[str, Any]:
        """:meth:`record` keywords for ``views``: ``rig`` (the source's own cameras and look,
        :meth:`options`) or ``unseen`` (camera poses and surfaces no training draw of the
        source uses, with real imaging); a source that cannot draw unseen views refuses."""
        if views == "rig":
            return self.options(args)
        raise InvalidInputError(f"the {type(self).__name__} data set source draws no {views!r} "
                                "views")

    @abc.abstractmethod
    def record(
        self,
        gripper: str,
        root: Path,
        *,
        sequences: int,
        frames: int,
        stride: int,
        cameras: int,
        image_size: tuple[int, int],
        seed: int,
        workers: int = 1,
        **options: Any,
    ) -> Path:
        """Record ``sequences`` test sequences of ``gripper`` under ``root`` and return ``root``.

        Args:
            gripper: whose sequences.
            root: output folder.
            sequences: sequences to record.
            frames: time steps per sequence.
            stride: control ticks between time steps.
            cameras: cameras per time step.
            image_size: camera image (width, height).
            seed: the draw's seed.
            workers: parallel recording processes.
            options: the source's own settings (:meth:`options`).
        """


@runtime_checkable
class GroundTruthSource(Protocol):
    """Implemented by simulated drivers that know the true force, contacts and objects."""

    def ground_truth(self) -> GroundTruth:
        """The world's true state now."""
        ...
