"""One small error hierarchy, so callers can catch by what went wrong rather than by module."""

from __future__ import annotations


class VpecError(Exception):
    """Base of every error vpec-skills raises on purpose."""


class InvalidInputError(VpecError, ValueError):
    """Bad input: wrong shape, dtype, range or format. The message names the problem."""


class PluginError(VpecError):
    """A plugin could not be found, imported or used."""


class PluginNotFoundError(PluginError, LookupError):
    """No plugin of that name is registered in the namespace."""


class PluginLoadError(PluginError):
    """A registered plugin failed to import or construct; ``__cause__`` is the original error."""


class PluginInterfaceError(PluginError, TypeError):
    """A loaded plugin does not implement the interface its namespace requires."""


class BackendUnavailableError(PluginError, ImportError):
    """An optional runtime (ONNX Runtime, OpenVINO) was asked for but is not installed here; the
    message names the package or extra that brings it."""


class CheckpointError(VpecError):
    """A model checkpoint is missing, corrupt or does not match the model."""


class CheckpointNotFoundError(CheckpointError, FileNotFoundError):
    """The checkpoint file is not there (as opposed to there and unreadable)."""


class CalibrationError(VpecError):
    """A calibration could not be computed or loaded."""


class DriverError(VpecError):
    """The robot driver failed."""


class DriverUnavailableError(DriverError):
    """The driver's backend (a robot, a library) is not present here."""


class DriverFault(DriverError):
    """The robot reported a fault; ``flags`` names them."""

    def __init__(self, message: str, flags: frozenset[str] = frozenset()) -> None:
        super().__init__(message)
        self.flags = flags


class EffortLimitError(DriverFault):
    """An actuator passed its effort limit (a guarded contact / motor trip)."""


class RunStopError(DriverFault):
    """The run-stop (e-stop) is engaged."""


class NotHomedError(DriverError):
    """A joint that needs homing has not been homed."""


class UnsupportedCommandError(DriverError):
    """The driver does not support this command (e.g. velocity mode on a joint)."""


class EstimatorError(VpecError):
    """The pressure estimator gave no estimate for a frame (a timeout, an absent server, a
    refused frame). A skill counts it as a dropped frame."""


class CameraError(VpecError):
    """A camera is missing or stopped delivering frames."""


class SensorError(VpecError):
    """A pressure sensor is missing or stopped delivering frames."""


class SafetyStop(VpecError):
    """A skill's safety guard stopped the robot; ``reason`` is a reason code."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason
