"""The ONNX Runtime and OpenVINO backends against torch: the same logits, the same pressure.

Each runs where its runtime is installed (CI installs ONNX Runtime) and is skipped elsewhere.
Logits must agree to 1e-4 of their largest magnitude: the bundled models' logits reach about
90, where torch's own float32 result lies 1.7e-4 from a float64 one, so a bare 1e-4 would
test float32 rounding, not the export. The untrained network's logits are of order one, so
there the bound is 1e-4 absolute.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from vpec_vpecnet.checkpoint import save_model
from vpec_vpecnet.estimator import VpecNetEstimator
from vpec_vpecnet.model import build_light
from vpec_vpecnet.runtime import (
    AUTO,
    FASTEST_FIRST,
    ONNXRUNTIME,
    OPENVINO,
    TORCH,
    UNTIMED_ENV,
    ExportedModel,
    choose_backend,
    fastest,
    installed_backends,
)

from vpec_skills.errors import BackendUnavailableError, InvalidInputError
from vpec_skills.types import Frame

TOLERANCE = 1e-4
ONNX_BACKENDS = [
    pytest.param(b, marks=pytest.mark.skipif(b not in installed_backends(),
                                             reason=f"{b} is not installed"))
    for b in (ONNXRUNTIME, OPENVINO)
]


def _close(got: np.ndarray, ref: np.ndarray) -> None:
    diff = float(np.abs(got - ref).max())
    assert diff <= TOLERANCE * max(1.0, float(np.abs(ref).max())), diff


def _random_frame(seed: int = 0, width: int = 480, height: int = 384) -> Frame:
    """Random pixels, seen by a camera looking obliquely down at the sensor."""
    import cv2

    K = np.array([[0.9 * width, 0, width / 2], [0, 0.9 * width, height / 2], [0, 0, 1]])
    tilt = 0.5
    R = cv2.Rodrigues(np.array([np.pi + tilt, 0.0, 0.0]))[0]
    cam = np.array([0.115, 0.065 + 0.45 * np.sin(tilt), 0.45 * np.cos(tilt)])
    H = K @ np.column_stack([R[:, 0], R[:, 1], -R @ cam])
    img = np.random.default_rng(seed).integers(0, 255, (height, width, 3), dtype=np.uint8)
    return Frame(img, 0.0, camera="bench", homography=H / H[2, 2])


def _sim_frame(gripper: str) -> Frame:
    pytest.importorskip("mujoco")
    from vpec_sim.camera import SimCamera
    from vpec_sim.driver import SimDriver

    drv = SimDriver(seed=0, gripper=gripper)
    drv.press_until(4.0)
    with SimCamera(drv, view=0, width=480, height=384) as cam:
        return cam.read()


@pytest.fixture(scope="module")
def untrained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    torch.manual_seed(0)
    return save_model(tmp_path_factory.mktemp("rt") / "m.pt", build_light(), "tendon")


@pytest.mark.parametrize("backend", ONNX_BACKENDS)
def test_untrained_logits_match_torch_on_random_input(backend: str, untrained: Path) -> None:
    ref = VpecNetEstimator(str(untrained), backend=TORCH, threads=2)
    got = VpecNetEstimator(str(untrained), backend=backend, threads=2)
    assert got.backend == backend and ref.backend == TORCH
    w, h = ref.input_size
    x = np.random.default_rng(0).standard_normal((3, 3, h, w)).astype(np.float32)
    a, b = got.network(x), ref.network(x)
    assert float(np.abs(b).max()) < 10.0
    assert float(np.abs(a - b).max()) <= TOLERANCE


@pytest.mark.slow
@pytest.mark.parametrize("backend", ONNX_BACKENDS)
@pytest.mark.parametrize("gripper", ["tendon", "pneumatic"])
def test_bundled_models_match_torch_on_random_and_real_frames(backend: str, gripper: str) -> None:
    ref = VpecNetEstimator(gripper, backend=TORCH, threads=2)
    got = VpecNetEstimator(gripper, backend=backend, threads=2)
    frames = [_random_frame(seed=1), _sim_frame(gripper)]
    for frame in frames:
        x = ref._prepare(frame)[0][None]
        _close(got.network(x), ref.network(x))
        p_ref, p_got = ref.estimate(frame).pressure, got.estimate(frame).pressure
        assert np.array_equal(p_got > 0, p_ref > 0), "the same pixels pressed"
        np.testing.assert_allclose(p_got, p_ref, rtol=1e-4, atol=1e-3)
    assert ref.estimate(frames[1]).force > 0.5, "the real frame is pressed"
    flat_ref = VpecNetEstimator(gripper, backend=TORCH, magnitude="class")
    flat_got = VpecNetEstimator(gripper, backend=backend, magnitude="class")
    for frame in frames:
        assert np.array_equal(flat_got.estimate(frame).pressure, flat_ref.estimate(frame).pressure)


@pytest.mark.parametrize("backend", ONNX_BACKENDS)
def test_flip_averaging_and_batches_match_torch(backend: str, untrained: Path) -> None:
    ref = VpecNetEstimator(str(untrained), backend=TORCH, tta="flip")
    got = VpecNetEstimator(str(untrained), backend=backend, tta="flip")
    w, h = ref.input_size
    x = np.random.default_rng(2).standard_normal((2, 3, h, w)).astype(np.float32)
    _close(got.network(x), ref.network(x))
    frames = [_random_frame(seed=s) for s in range(3)]
    batch = [p.pressure for p in got.estimate_batch(frames)]
    for f, p in zip(frames, batch, strict=True):
        np.testing.assert_allclose(p, got.estimate(f).pressure, rtol=1e-5, atol=1e-4)


def test_auto_takes_the_fastest_installed(monkeypatch: pytest.MonkeyPatch) -> None:
    cpu = torch.device("cpu")
    have = installed_backends()
    assert TORCH in have
    assert choose_backend(AUTO, cpu) == next(b for b in FASTEST_FIRST if b in have)
    monkeypatch.setattr("vpec_vpecnet.runtime.installed_backends", lambda: (TORCH,))
    assert choose_backend(AUTO, cpu) == TORCH
    with pytest.raises(BackendUnavailableError, match=r"vpec-skills\[onnx\]"):
        choose_backend(ONNXRUNTIME, cpu)
    assert choose_backend(AUTO, torch.device("cuda")) == TORCH, "a GPU runs torch"


def test_refuses_unknown_backends_and_onnx_on_a_gpu() -> None:
    with pytest.raises(InvalidInputError, match="unknown backend"):
        choose_backend("tensorrt", torch.device("cpu"))
    with pytest.raises(InvalidInputError, match="CPU"):
        choose_backend(ONNXRUNTIME, torch.device("cuda"))


@pytest.mark.parametrize("backend", ONNX_BACKENDS)
def test_an_exported_model_evaluates_as_its_checkpoint(backend: str, untrained: Path) -> None:
    """:class:`ExportedModel` (``vpec evaluate`` on an ``.onnx``) gives torch's logits, with
    and without the flip, and passes for the model the evaluation code expects."""
    from vpec_vpecnet.checkpoint import load_model
    from vpec_vpecnet.onnx_export import checkpoint_metadata, export_bytes

    net, ck = load_model(untrained)
    meta = checkpoint_metadata(ck, net)
    model = ExportedModel(export_bytes(net), meta, backend=backend)
    assert model.input_size == net.input_size and model.variant == "light"
    assert next(model.parameters()).device.type == "cpu"
    x = torch.from_numpy(np.random.default_rng(3).standard_normal(
        (2, 3, net.input_size[1], net.input_size[0])).astype(np.float32))
    for flip in (False, True):
        net.flip_average = model.flip_average = flip
        with torch.inference_mode():
            _close(model(x).numpy(), net(x).numpy())


def test_an_exported_model_needs_an_onnx_runtime(
    monkeypatch: pytest.MonkeyPatch, untrained: Path
) -> None:
    import vpec_vpecnet.runtime as rt

    monkeypatch.setattr(rt, "installed_backends", lambda: (TORCH,))
    with pytest.raises(BackendUnavailableError, match="ONNX Runtime or OpenVINO"):
        ExportedModel(b"", {"input_size": [240, 192], "variant": "light"})


def test_estimator_reports_its_backend(untrained: Path) -> None:
    est: Any = VpecNetEstimator(str(untrained))
    assert est.backend == choose_backend(AUTO, torch.device("cpu")), "the suite does not time"
    assert est.network.backend == est.backend


def test_fastest_keeps_the_network_with_the_lowest_median_time() -> None:
    now = [0.0]
    cost = {"a": [0.010, 0.010, 0.050, 0.010], "b": [0.020, 0.012, 0.012, 0.012]}
    calls = {"a": 0, "b": 0}

    def net(name: str) -> Any:
        def run(x: np.ndarray) -> np.ndarray:
            now[0] += cost[name][calls[name]]
            calls[name] += 1
            return x
        return run

    x = np.zeros((1, 3, 4, 4), np.float32)
    assert fastest({"a": net("a"), "b": net("b")}, x, runs=3, clock=lambda: now[0]) == "a"
    assert calls == {"a": 4, "b": 4}, "one warm-up, then three timed runs each"
    with pytest.raises(InvalidInputError):
        fastest({}, x)


def test_auto_times_both_onnx_runtimes_where_both_are_installed(
    monkeypatch: pytest.MonkeyPatch, untrained: Path
) -> None:
    built: list[str] = []
    timed: list[set[str]] = []

    class Fake:
        def __init__(self, backend: str) -> None:
            self.backend = backend

        def __call__(self, x: np.ndarray) -> np.ndarray:
            return np.zeros((x.shape[0], 9, *x.shape[2:]), np.float32)

    def make(backend: str, model: bytes, threads: int, flip: bool) -> Fake:
        built.append(backend)
        return Fake(backend)

    def pick(nets: Any, x: np.ndarray) -> str:
        timed.append(set(nets))
        assert x.shape == (1, 3, 192, 240)
        return OPENVINO

    both = lambda: (TORCH, ONNXRUNTIME, OPENVINO)  # noqa: E731
    monkeypatch.setattr("vpec_vpecnet.runtime.installed_backends", both)
    monkeypatch.setattr("vpec_vpecnet.estimator.installed_backends", both)
    monkeypatch.setattr("vpec_vpecnet.estimator.onnx_network", make)
    monkeypatch.setattr("vpec_vpecnet.estimator.fastest", pick)
    assert os.environ.get(UNTIMED_ENV) == "1", "the suite's conftest fixes the choice"
    fixed: Any = VpecNetEstimator(str(untrained))
    assert timed == [] and fixed.backend == ONNXRUNTIME, "untimed: the FASTEST_FIRST order"
    monkeypatch.setenv(UNTIMED_ENV, "0")
    est: Any = VpecNetEstimator(str(untrained))
    assert timed == [{ONNXRUNTIME, OPENVINO}] and est.backend == OPENVINO
    assert est.network.backend == OPENVINO
    built.clear()
    named: Any = VpecNetEstimator(str(untrained), backend=ONNXRUNTIME)
    assert built == [ONNXRUNTIME] and named.backend == ONNXRUNTIME, "a named backend is not timed"
