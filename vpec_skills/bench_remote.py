"""``vpec bench remote``: the latency a served estimator adds, and the rate through it.

The estimator is served by ``vpec serve estimator`` in a child process on localhost and reached
through the ``remote`` estimator, both by name, so this module imports neither. The same
estimator also runs in this process on the same frame; the difference is what serving adds
(encoding, the copy through ZeroMQ, decoding), for raw and JPEG frames.
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
from collections.abc import Iterator
from functools import partial
from typing import Any

import numpy as np

from vpec_skills.bench import machine, timings
from vpec_skills.errors import EstimatorError
from vpec_skills.registry import load_estimator, require
from vpec_skills.types import Frame

ENCODINGS = ("raw", "jpeg")


def bench_frame(width: int, height: int) -> Frame:
    """A textured frame with two fingertip-like pressure patches drawn in green (what the
    ``fake`` estimator reads), so a JPEG of it is about as large as one of a camera image."""
    rng = np.random.default_rng(0)
    vv, uu = np.indices((height, width))
    img = np.empty((height, width, 3), np.uint8)
    base = 80 + 60 * uu / width + rng.normal(0, 6, (height, width))
    img[..., 0] = np.clip(base, 0, 255)
    img[..., 2] = np.clip(base[::-1], 0, 255)
    blob = sum(np.exp(-((uu - u) ** 2 + (vv - height / 2) ** 2) / (2 * 9.0**2))
               for u in (width * 0.45, width * 0.55))
    img[..., 1] = np.clip(40 * blob, 0, 255)
    H = np.array([[1000.0, 0, 10.0], [0, 1000.0, 10.0], [0, 0, 1]])
    return Frame(img, 0.0, "bench", homography=H)


@contextlib.contextmanager
def served(estimator: str, options: dict[str, Any]) -> Iterator[str]:
    """Serve ``estimator`` from a child ``vpec serve estimator``; yield its address."""
    cmd = [sys.executable, "-m", "vpec_skills.cli.main", "serve", "estimator",
           "--estimator", estimator, "--bind", "tcp://127.0.0.1:*"]
    for k, v in options.items():
        cmd += ["--opt", f"{k}={v}"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        if " on " not in line:
            proc.kill()
            err = proc.communicate(timeout=60)[1].strip().splitlines()
            raise EstimatorError(f"`vpec {' '.join(cmd[3:])}` did not start: "
                                 f"{err[-1] if err else line.strip()}")
        yield line.split(" on ", 1)[1].strip()
    finally:
        if proc.poll() is None:
            proc.terminate()
            proc.communicate(timeout=60)


def bench_remote(estimator: str = "fake", options: dict[str, Any] | None = None, n: int = 200,
                 width: int = 480, height: int = 384, timeout: float = 60.0) -> dict[str, Any]:
    """Latency percentiles of ``estimator`` in this process and through ``remote`` (raw and
    JPEG frames), the difference of their p50 and p90 (what serving adds) and the bytes sent
    per frame."""
    require("vpec_skills.estimators", "remote")
    opts = dict(options or {})
    frame = bench_frame(width, height)
    with load_estimator(estimator, **opts) as local:
        out: dict[str, Any] = {"estimator": estimator, "options": opts, "width": width,
                               "height": height, "local": timings(lambda: local.estimate(frame),
                                                                   n, warmup=3)}
    with served(estimator, opts) as address:
        for enc in ENCODINGS:
            with load_estimator("remote", address=address, encoding=enc, timeout=timeout) as est:
                r: dict[str, Any] = dict(timings(partial(est.estimate, frame), n, warmup=3))
                r["frame_bytes"] = getattr(est, "frame_bytes", None)
            r["added_p50_ms"] = r["p50_ms"] - out["local"]["p50_ms"]
            r["added_p90_ms"] = r["p90_ms"] - out["local"]["p90_ms"]
            out[enc] = r
    out["address"] = "localhost"
    out["machine"] = machine()
    return out
