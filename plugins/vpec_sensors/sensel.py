"""The ``sensel`` sensor: a Sensel Morph through Sensel's own Python API (``sensel.py`` of
github.com/sensel/sensel-api, sensel-lib-wrappers/sensel-lib-python, with libsensel installed).

The Morph has 185 x 105 sensels at 1.25 mm. Its ``force_array`` values are converted with VPEC's
constant (1736 counts per newton, the unit VPEC's recordings store), so frames recorded here
match the published data; pass ``newtons_per_count`` for a different calibration. The scale
has not been checked on a device here: put a known weight on the sensor once (500 g = 4.90 N)
and compare ``SensorFrame.force`` before recording a data set.
"""

from __future__ import annotations

import contextlib
import importlib
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from vpec_skills.data.sequence import SENSEL_COUNTS_PER_NEWTON, SENSEL_PITCH
from vpec_skills.errors import InvalidInputError, SensorError
from vpec_skills.interfaces import PressureSensor
from vpec_skills.types import SensorFrame


class SenselSensor(PressureSensor):
    """A Sensel Morph pressure sensor.

    Args:
        device: index into Sensel's device list (0 = the first Morph found).
        newtons_per_count: force per ``force_array`` unit (default VPEC's 1 / 1736 N).
        pitch: sensel pitch (m).
        max_frame_rate: frame rate asked of the sensor (Hz), None keeps its default.
        timeout_s: how long :meth:`read` waits for a frame before raising SensorError.
        clock: time source (s) for frame timestamps.
    """

    def __init__(
        self,
        device: int = 0,
        newtons_per_count: float = 1.0 / SENSEL_COUNTS_PER_NEWTON,
        pitch: float = SENSEL_PITCH,
        max_frame_rate: int | None = None,
        timeout_s: float = 1.0,
        clock: Callable[[], float] | None = None,
    ) -> None:
        if newtons_per_count <= 0 or pitch <= 0:
            raise InvalidInputError("newtons_per_count and pitch must be positive")
        self.device = int(device)
        self.newtons_per_count = float(newtons_per_count)
        self.pitch = float(pitch)
        self.max_frame_rate = max_frame_rate
        self.timeout_s = float(timeout_s)
        self.clock = clock or time.monotonic
        self.shape: tuple[int, int] = (105, 185)
        self._api: Any = None
        self._handle: Any = None
        self._frame: Any = None
        self._reads = 0

    def _check(self, what: str, error: Any) -> None:
        if error:
            raise SensorError(f"Sensel {what} failed (error {error})")

    def open(self) -> None:
        if self._handle is not None:
            return
        try:
            api = importlib.import_module("sensel")
        except (ImportError, OSError) as exc:
            raise SensorError(
                "the sensel sensor needs Sensel's Python API: install libsensel from "
                "github.com/sensel/sensel-api (sensel-install) and put "
                "sensel-lib-wrappers/sensel-lib-python/sensel.py on PYTHONPATH "
                f"({type(exc).__name__}: {exc})"
            ) from exc
        error, devices = api.getDeviceList()
        self._check("getDeviceList", error)
        if devices is None or devices.num_devices <= self.device:
            found = 0 if devices is None else devices.num_devices
            raise SensorError(
                f"no Sensel Morph number {self.device}: {found} found (is it plugged in? "
                "on Linux, is your user in the dialout group?)"
            )
        error, handle = api.openDeviceByID(devices.devices[self.device].idx)
        self._check("openDeviceByID", error)
        if handle is None:
            raise SensorError(f"could not open Sensel Morph number {self.device}")
        self._api, self._handle = api, handle
        try:
            error, info = api.getSensorInfo(handle)
            self._check("getSensorInfo", error)
            self.shape = (int(info.num_rows), int(info.num_cols))
            if self.max_frame_rate is not None:
                self._check("setMaxFrameRate", api.setMaxFrameRate(handle, self.max_frame_rate))
            self._check(
                "setFrameContent", api.setFrameContent(handle, api.FRAME_CONTENT_PRESSURE_MASK)
            )
            error, self._frame = api.allocateFrameData(handle)
            self._check("allocateFrameData", error)
            self._check("startScanning", api.startScanning(handle))
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        api, handle, frame = self._api, self._handle, self._frame
        self._api = self._handle = self._frame = None
        if api is None or handle is None:
            return
        with contextlib.suppress(Exception):
            api.stopScanning(handle)
        if frame is not None:
            with contextlib.suppress(Exception):
                api.freeFrameData(handle, frame)
        with contextlib.suppress(Exception):
            api.close(handle)

    def read(self) -> SensorFrame:
        self.open()
        api, handle, frame = self._api, self._handle, self._frame
        deadline = self.clock() + self.timeout_s
        while True:
            self._check("readSensor", api.readSensor(handle))
            error, n = api.getNumAvailableFrames(handle)
            self._check("getNumAvailableFrames", error)
            if n > 0:
                break
            if self.clock() >= deadline:
                raise SensorError(
                    f"the Sensel Morph delivered no frame within {self.timeout_s:.1f} s after "
                    f"{self._reads} frames (unplugged?)"
                )
        for _ in range(n):
            self._check("getFrame", api.getFrame(handle, frame))
        rows, cols = self.shape
        fa = frame.force_array
        if hasattr(fa, "contents"):  # a ctypes pointer, as sensel.py allocates it
            counts = np.ctypeslib.as_array(fa, shape=(rows * cols,)).astype(np.float64)
        else:
            counts = np.asarray(fa, np.float64)[: rows * cols]
        newtons = counts.reshape(rows, cols) * self.newtons_per_count
        self._reads += 1
        return SensorFrame(pressure=newtons / self.pitch**2, pitch=self.pitch,
                           timestamp=float(self.clock()))
