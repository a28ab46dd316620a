"""Where VPEC-Net's forward pass runs: torch (the reference), ONNX Runtime or OpenVINO.

Each backend takes normalised crops (N, 3, H, W) float32 and returns the 9-class logits
(N, 9, H, W) float32 as NumPy, so decoding is the same code whichever ran. ``auto`` picks the
fastest one installed on a CPU (:data:`FASTEST_FIRST`; where both ONNX runtimes are installed,
the estimator times them on the model and keeps the faster, :func:`fastest`), and torch on a
GPU. ONNX Runtime and OpenVINO run the graph :mod:`vpec_vpecnet.onnx_export` writes,
in float32 (OpenVINO would otherwise use bf16 on CPUs that have it, and lose the parity); the
test-time flip is done here, the same way :class:`~vpec_vpecnet.model.FPN` does it in torch.
"""

from __future__ import annotations

import importlib.util
import os
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
import torch

from vpec_skills.errors import BackendUnavailableError, InvalidInputError
from vpec_vpecnet.model import FPN, NUM_CLASSES
from vpec_vpecnet.onnx_export import INPUT, import_optional

TORCH, ONNXRUNTIME, OPENVINO = "torch", "onnxruntime", "openvino"
BACKENDS = (TORCH, ONNXRUNTIME, OPENVINO)
AUTO = "auto"
FASTEST_FIRST = (ONNXRUNTIME, OPENVINO, TORCH)
"""The order ``auto`` tries on a CPU. Either ONNX runtime ran the networks 1.3-2.5 x faster
than torch on the 2-core development machine; which of the two was faster changed with the
model and the run (docs/performance.md), so where both are installed they are timed."""
UNTIMED_ENV = "VPEC_UNTIMED_BACKEND"
"""Set to 1, ``auto`` does not time the two ONNX runtimes: it takes them in
:data:`FASTEST_FIRST` order, so that which one runs does not depend on the machine's load (the
test suite sets it)."""
ONNX_BACKENDS = (ONNXRUNTIME, OPENVINO)
EXTRA = {ONNXRUNTIME: "onnx", OPENVINO: "openvino"}
"""The vpec-skills extra that installs each optional backend."""

Logits = npt.NDArray[np.float32]
Network = Callable[[Logits], Logits]
"""A backend's forward pass: crops (N, 3, H, W) -> logits (N, 9, H, W), float32."""


def fastest(
    networks: Mapping[str, Network], x: Logits, runs: int = 3,
    clock: Callable[[], float] = time.perf_counter,
) -> str:
    """The name of the network that runs ``x`` fastest: one warm-up each, then the median of
    ``runs`` runs, taken in turn so a change in the machine's load falls on all of them."""
    if not networks:
        raise InvalidInputError("fastest() needs at least one network")
    for net in networks.values():
        net(x)
    times: dict[str, list[float]] = {name: [] for name in networks}
    for _ in range(max(1, runs)):
        for name, net in networks.items():
            start = clock()
            net(x)
            times[name].append(clock() - start)
    return min(times, key=lambda name: (float(np.median(times[name])), name))


def timed_choice() -> bool:
    """Whether ``auto`` times the ONNX runtimes (unless :data:`UNTIMED_ENV` is set to 1)."""
    return os.environ.get(UNTIMED_ENV, "") != "1"


def installed_backends() -> tuple[str, ...]:
    """The backends this machine can run, in :data:`BACKENDS` order."""
    return tuple(b for b in BACKENDS if b == TORCH or importlib.util.find_spec(b) is not None)


def choose_backend(backend: str, device: torch.device) -> str:
    """The backend to run for ``backend`` ("auto" or a name) on ``device``.

    Raises:
        InvalidInputError: an unknown name, or an ONNX backend asked to run on a GPU.
        BackendUnavailableError: a named backend that is not installed.
    """
    if backend == AUTO:
        if device.type != "cpu":
            return TORCH
        have = installed_backends()
        return next(b for b in FASTEST_FIRST if b in have)
    if backend not in BACKENDS:
        raise InvalidInputError(
            f"unknown backend {backend!r}; backends: {AUTO}, {', '.join(BACKENDS)}")
    if backend != TORCH and device.type != "cpu":
        raise InvalidInputError(f"the {backend} backend runs on the CPU; use device='cpu'")
    if backend not in installed_backends():
        raise BackendUnavailableError(
            f"the {backend} backend is not installed: pip install 'vpec-skills[{EXTRA[backend]}]'")
    return backend


def flip_mean(run: Network, x: Logits) -> Logits:
    """The mean of ``run`` on ``x`` and on its left-right mirror (mirrored back)."""
    n = x.shape[0]
    both = run(np.concatenate([x, x[..., ::-1]]))
    out: Logits = 0.5 * (both[:n] + both[n:, ..., ::-1])
    return out


class TorchNetwork:
    """The torch model itself (its ``flip_average`` applies)."""

    backend = TORCH

    def __init__(self, net: FPN, device: torch.device) -> None:
        self.net, self.device = net, device

    def __call__(self, x: Logits) -> Logits:
        t = torch.from_numpy(np.ascontiguousarray(x)).to(self.device)
        with torch.inference_mode():
            out = self.net(t)
        return np.asarray(out.cpu().numpy(), dtype=np.float32)


class OnnxRuntimeNetwork:
    """An ONNX Runtime CPU session on the exported graph, all graph optimisations on.

    Its threads sleep between runs rather than spin: on two cores shared with the simulator
    (or torch), spinning workers took the cores the others needed, and on the loaded
    development machine a spinning session ran the light network at half the speed.
    """

    backend = ONNXRUNTIME

    def __init__(self, model: bytes, threads: int, flip: bool = False) -> None:
        ort = import_optional(ONNXRUNTIME, EXTRA[ONNXRUNTIME])
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = max(1, int(threads))
        opts.inter_op_num_threads = 1
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        self.session: Any = ort.InferenceSession(model, opts, providers=["CPUExecutionProvider"])
        self.flip = flip
        self.version = str(ort.__version__)

    def _run(self, x: Logits) -> Logits:
        out = self.session.run(None, {INPUT: np.ascontiguousarray(x, dtype=np.float32)})[0]
        return np.asarray(out, dtype=np.float32)

    def __call__(self, x: Logits) -> Logits:
        return flip_mean(self._run, x) if self.flip else self._run(x)


class OpenVinoNetwork:
    """The exported graph compiled by OpenVINO for the CPU: latency hint, float32."""

    backend = OPENVINO

    def __init__(self, model: bytes, threads: int, flip: bool = False) -> None:
        ov = import_optional(OPENVINO, EXTRA[OPENVINO])
        core = ov.Core()
        config = {"INFERENCE_NUM_THREADS": max(1, int(threads)), "PERFORMANCE_HINT": "LATENCY",
                  "INFERENCE_PRECISION_HINT": "f32"}
        self.compiled: Any = core.compile_model(core.read_model(model), "CPU", config)
        self.request: Any = self.compiled.create_infer_request()
        self.flip = flip
        self.version = str(ov.get_version())

    def _run(self, x: Logits) -> Logits:
        self.request.infer({0: np.ascontiguousarray(x, dtype=np.float32)})
        return np.array(self.request.get_output_tensor(0).data, dtype=np.float32)

    def __call__(self, x: Logits) -> Logits:
        return flip_mean(self._run, x) if self.flip else self._run(x)


def onnx_network(backend: str, model: bytes, threads: int, flip: bool) -> Network:
    """The ONNX Runtime or OpenVINO network on exported ``model`` bytes."""
    cls = OnnxRuntimeNetwork if backend == ONNXRUNTIME else OpenVinoNetwork
    return cls(model, threads, flip)


class ExportedModel(torch.nn.Module):
    """An exported ``.onnx`` model on an ONNX backend, called as :class:`FPN` is (tensors in,
    logits tensor out; ``input_size``, ``variant``, ``flip_average``), so the evaluation runs
    a quantised or exported model through the same code as a checkpoint."""

    def __init__(self, model: bytes, meta: Mapping[str, Any], backend: str = AUTO,
                 threads: int | None = None) -> None:
        super().__init__()
        w, h = meta["input_size"]
        self.input_size = (int(w), int(h))
        self.variant = str(meta["variant"])
        self.classes = int(meta.get("classes", NUM_CLASSES))
        self.flip_average = False
        self.backend = choose_backend(backend, torch.device("cpu"))
        if self.backend == TORCH:
            raise BackendUnavailableError(
                "an .onnx model needs ONNX Runtime or OpenVINO: pip install 'vpec-skills[onnx]'")
        self._model = model
        self._threads = int(threads) if threads is not None else torch.get_num_threads()
        self._nets: dict[bool, Network] = {}
        self._anchor = torch.nn.Parameter(torch.zeros(0), requires_grad=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        flip = bool(self.flip_average)
        if flip not in self._nets:
            self._nets[flip] = onnx_network(self.backend, self._model, self._threads, flip)
        out = self._nets[flip](x.detach().cpu().numpy().astype(np.float32, copy=False))
        return torch.from_numpy(out)
