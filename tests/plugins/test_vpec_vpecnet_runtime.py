"""The ONNX Runtime and OpenVINO backends against torch: the same logits, the same pressure.

Each runs where its runtime is installed (CI installs ONNX Runtime) and is skipped elsewhere.
Logits must agree to 1e-4 of their largest magnitude: the bundled models' logits reach about
90, where torch's own float32 result lies 1.7e-4 from a float64 one, so a bare 1e-4 would
test float32 rounding, not the export. The untrained network's logits are of order one, so
there the bound is 1e-4 absolute.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from vpec_vpecnet.bench import bench_frame
from vpec_vpecnet.checkpoint import save_model
from vpec_vpecnet.estimator import VpecNetEstimator
from vpec_vpecnet.model import build_light
from vpec_vpecnet.runtime import (
    AUTO,
    FASTEST_FIRST,
    ONNXRUNTIME,
    OPENVINO,
    TORCH,
    choose_backend,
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
    frames = [bench_frame(seed=1), _sim_frame(gripper)]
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
    frames = [bench_frame(seed=s) for s in range(3)]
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


def test_estimator_reports_its_backend(untrained: Path) -> None:
    est: Any = VpecNetEstimator(str(untrained))
    assert est.backend == choose_backend(AUTO, torch.device("cpu"))
    assert est.network.backend == est.backend
