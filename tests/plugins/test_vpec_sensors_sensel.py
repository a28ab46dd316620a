"""The sensel sensor: a clear error without Sensel's API, and the frame path against a stand-in
``sensel`` module with the API's function names."""

from __future__ import annotations

import ctypes
import sys
import types
from typing import Any

import numpy as np
import pytest
from vpec_sensors.sensel import SenselSensor

from vpec_skills.errors import SensorError


def _fake_sensel(log: list[str], devices: int = 1, frames: int = 1) -> types.ModuleType:
    api = types.ModuleType("sensel")
    api.FRAME_CONTENT_PRESSURE_MASK = 0x01  # type: ignore[attr-defined]
    n = 105 * 185
    buf = (ctypes.c_float * n)()
    buf[0] = 1736.0
    buf[n - 1] = 3472.0
    frame = types.SimpleNamespace(force_array=ctypes.cast(buf, ctypes.POINTER(ctypes.c_float)))
    state = {"frames": frames}

    def rec(name: str, ret: Any = 0) -> Any:
        def f(*a: Any) -> Any:
            log.append(name)
            return ret
        return f

    api.getDeviceList = rec("getDeviceList", (0, types.SimpleNamespace(  # type: ignore[attr-defined]
        num_devices=devices, devices=[types.SimpleNamespace(idx=7)] * devices)))
    api.openDeviceByID = rec("openDeviceByID", (0, "handle"))  # type: ignore[attr-defined]
    api.getSensorInfo = rec("getSensorInfo", (0, types.SimpleNamespace(  # type: ignore[attr-defined]
        num_rows=105, num_cols=185, width=230.0, height=130.0)))
    api.setFrameContent = rec("setFrameContent")  # type: ignore[attr-defined]
    api.allocateFrameData = rec("allocateFrameData", (0, frame))  # type: ignore[attr-defined]
    api.startScanning = rec("startScanning")  # type: ignore[attr-defined]
    api.readSensor = rec("readSensor")  # type: ignore[attr-defined]

    def available(h: Any) -> tuple[int, int]:
        k, state["frames"] = state["frames"], 0
        return 0, k

    api.getNumAvailableFrames = available  # type: ignore[attr-defined]
    api.getFrame = rec("getFrame")  # type: ignore[attr-defined]
    api.stopScanning = rec("stopScanning")  # type: ignore[attr-defined]
    api.freeFrameData = rec("freeFrameData")  # type: ignore[attr-defined]
    api.close = rec("close")  # type: ignore[attr-defined]
    api._buf = buf  # type: ignore[attr-defined]
    return api


def test_without_sensel_api(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "sensel", None)
    with pytest.raises(SensorError, match="sensel-api"):
        SenselSensor().read()


def test_frame_in_pascal(monkeypatch: pytest.MonkeyPatch) -> None:
    log: list[str] = []
    monkeypatch.setitem(sys.modules, "sensel", _fake_sensel(log))
    t = iter([0.0, 2.5])
    with SenselSensor(clock=lambda: next(t)) as s:
        f = s.read()
    assert f.pressure.shape == (105, 185)
    assert f.pressure[0, 0] == pytest.approx(1.0 / 0.00125**2)
    assert f.pressure[104, 184] == pytest.approx(2.0 / 0.00125**2)
    assert f.force == pytest.approx(3.0)
    assert f.timestamp == 2.5
    assert log[:6] == ["getDeviceList", "openDeviceByID", "getSensorInfo", "setFrameContent",
                       "allocateFrameData", "startScanning"]
    assert log[-3:] == ["stopScanning", "freeFrameData", "close"]


def test_no_device_and_no_frames(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "sensel", _fake_sensel([], devices=0))
    with pytest.raises(SensorError, match="0 found"):
        SenselSensor().open()
    monkeypatch.setitem(sys.modules, "sensel", _fake_sensel([], frames=0))
    clock = iter(np.arange(0.0, 10.0, 0.5))
    with SenselSensor(timeout_s=1.0, clock=lambda: float(next(clock))) as s, pytest.raises(
        SensorError, match="no frame within"
    ):
        s.read()
