"""Speed of the vpecnet estimator: frames per second and latency percentiles, batch 1 by default.

Times the whole ``estimate_batch`` path (crop, normalise, network, decode, map back into the
frame) on a 480 x 384 frame, and the network alone. Weights do not change the speed, so the
model is built with random weights (no bundled checkpoint is needed for ``full``).
"""

from __future__ import annotations

import platform
import time
from typing import Any

import numpy as np
import torch

from vpec_skills.types import Frame
from vpec_vpecnet.estimator import VpecNetEstimator, pick_device
from vpec_vpecnet.model import build_model


def bench_frame(width: int = 480, height: int = 384, seed: int = 0) -> Frame:
    """A random frame of a camera looking obliquely down at the sensor."""
    import cv2

    K = np.array([[0.9 * width, 0, width / 2], [0, 0.9 * width, height / 2], [0, 0, 1]])
    tilt = 0.5
    R = cv2.Rodrigues(np.array([np.pi + tilt, 0.0, 0.0]))[0]
    cam = np.array([0.115, 0.065 + 0.45 * np.sin(tilt), 0.45 * np.cos(tilt)])
    H = K @ np.column_stack([R[:, 0], R[:, 1], -R @ cam])
    img = np.random.default_rng(seed).integers(0, 255, (height, width, 3), dtype=np.uint8)
    return Frame(img, 0.0, camera="bench", homography=H / H[2, 2])


def _percentiles(times_s: list[float]) -> dict[str, float]:
    a = np.asarray(times_s) * 1000.0
    return {
        "latency_ms_p50": float(np.percentile(a, 50)),
        "latency_ms_p90": float(np.percentile(a, 90)),
        "latency_ms_p99": float(np.percentile(a, 99)),
        "latency_ms_mean": float(a.mean()),
    }


def bench_estimator(
    variant: str = "light",
    n: int = 50,
    batch: int = 1,
    threads: int = 2,
    device: str | None = None,
    warmup: int = 5,
) -> dict[str, Any]:
    """Benchmark the ``variant`` estimator on ``n`` batches of ``batch`` frames.

    Returns:
        variant, device, threads, batch, input size, fps (frames per second end to end),
        latency percentiles per batch (ms), and the network alone (``model_fps``,
        ``model_latency_ms_p50``).
    """
    torch.set_num_threads(int(threads))
    dev = pick_device(device)
    torch.manual_seed(0)
    net = build_model(variant)
    est = VpecNetEstimator.from_model(net, "tendon", device=dev, batch_size=batch)
    frames = [bench_frame(seed=i) for i in range(batch)]
    w, h = net.input_size
    x = torch.randn(batch, 3, h, w, device=dev)

    def sync() -> None:
        if dev.type == "cuda":
            torch.cuda.synchronize()

    with torch.inference_mode():
        for _ in range(warmup):
            est.estimate_batch(frames)
            net(x)
        sync()
        total: list[float] = []
        for _ in range(n):
            t = time.perf_counter()
            est.estimate_batch(frames)
            sync()
            total.append(time.perf_counter() - t)
        model_only: list[float] = []
        for _ in range(n):
            t = time.perf_counter()
            net(x)
            sync()
            model_only.append(time.perf_counter() - t)
    res: dict[str, Any] = {
        "variant": variant,
        "device": str(dev),
        "cpu": platform.processor() or platform.machine(),
        "threads": int(threads),
        "batch": int(batch),
        "input_size": list(net.input_size),
        "frame_size": [480, 384],
        "parameters": int(sum(p.numel() for p in net.parameters())),
        "n": int(n),
        "fps": float(batch * n / sum(total)),
        **_percentiles(total),
        "model_fps": float(batch * n / sum(model_only)),
        "model_latency_ms_p50": float(np.percentile(np.asarray(model_only) * 1000.0, 50)),
    }
    return res
