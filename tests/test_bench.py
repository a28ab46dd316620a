"""The benchmark harness (figures are reported by ``vpec bench``, never asserted here)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vpec_skills import bench
from vpec_skills.cli.main import main
from vpec_skills.errors import CheckpointError


def test_timings_counts_calls() -> None:
    calls = []
    r = bench.timings(lambda: calls.append(1), 7, warmup=2)
    assert len(calls) == 9 and r["n"] == 7
    assert r["p50_ms"] <= r["p90_ms"] <= r["p99_ms"]


def test_machine_names_cpu_and_cores() -> None:
    m = bench.machine()
    assert m["cores"] >= 1 and m["cpu"] and m["python"]
    assert {"onnxruntime", "openvino"} <= set(m), "the optional runtimes' versions, or None"


def test_interleaved_times_each_call_once_per_round() -> None:
    order: list[str] = []
    res = bench.interleaved({"a": lambda: order.append("a"), "b": lambda: order.append("b")},
                            3, warmup=1)
    assert order == ["a", "b"] * 4
    assert set(res) == {"a", "b"} and res["a"]["n"] == 3
    assert res["a"]["p50_ms"] <= res["a"]["p90_ms"] <= res["a"]["p99_ms"]


def test_estimator_bench_times_backends_side_by_side_with_stages(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["bench", "estimator", "--variants", "light", "--backends", "torch,openvino",
                 "--repeat", "2", "--threads", "1", "--json"]) == 0
    est = json.loads(capsys.readouterr().out)["estimator"]
    assert est["light/torch"]["backend"] == "torch"
    assert set(est["light/torch"]["stages"]) == {"crop", "normalise", "network", "decode",
                                                 "warp_back"}
    for stage in est["light/torch"]["stages"].values():
        assert stage["n"] == 2 and stage["p99_ms"] > 0
    ov = est["light/openvino"]
    assert ov.get("backend") == "openvino"
    assert "fps" in ov or "vpec-skills[openvino]" in ov["error"], "timed, or why not"


def test_loop_benchmark_runs_the_real_skill_loop() -> None:
    """Every timed tick is a whole control step of a running MakeContact (one telemetry row
    each, warm-up included), not a finished skill returning at once."""
    r = bench.bench_loop(20, width=160, height=120)
    assert r["n"] == 20 and r["steps"] == 20 + 10
    assert r["phase"] in ("approach", "regulate"), r["phase"]
    assert (r["width"], r["height"], r["target_ms"]) == (160, 120, 5.0)
    assert r["meets_target"] is (r["mean_ms"] <= 5.0)


def test_bench_cli_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "loop", "-n", "5", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["loop"]["n"] == 5 and "cpu" in doc["machine"]


def test_bench_cli_rejects_bad_n(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "loop", "-n", "0"]) == 1
    assert "-n must be at least 1" in capsys.readouterr().err


def test_estimator_bench_times_each_bundled_model(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "estimator", "--variants", "light", "--models", "tendon,pneumatic",
                 "-n", "2", "--threads", "1", "--json"]) == 0
    est = json.loads(capsys.readouterr().out)["estimator"]
    assert {"light/tendon", "light/pneumatic"} <= set(est)
    for key in ("light/tendon", "light/pneumatic"):
        assert est[key]["fps"] > 0 and len(est[key]["input_size"]) == 2
        assert est[key]["weights"] == f"bundled {key.split('/')[1]} model"
        assert est[key]["decoding"], "which decoding (and augmentation) was timed"
        assert est[key]["frame"].startswith(key.split("/")[1] + " pressing")
    assert main(["bench", "estimator", "--variants", "light", "-n", "1", "--threads", "1"]) == 0
    assert "estimator light 240x192" in capsys.readouterr().out


def test_estimator_bench_times_a_checkpoint_path_once_whatever_the_variants(
    tmp_path: Path,
) -> None:
    """A file names its own variant: it is keyed ``file/<path>`` and timed once, not once per
    variant asked for, and its entry says the model's arithmetic."""
    import torch
    from vpec_vpecnet.checkpoint import save_model
    from vpec_vpecnet.model import build_light

    torch.manual_seed(0)
    path = str(save_model(tmp_path / "m.pt", build_light(), "tendon"))
    est = bench.bench_estimator(("full", "light"), 1, threads=1, models=("tendon", path),
                                backends=("torch",))
    keys = {k for k in est if isinstance(est[k], dict)}
    assert keys == {"full/tendon/torch", "light/tendon/torch", f"file/{path}/torch"}
    assert est[f"file/{path}/torch"]["weights"] == path
    assert est[f"file/{path}/torch"]["precision"] == "float32"


def test_estimator_bench_reports_torch_cannot_run_an_onnx_file(tmp_path: Path) -> None:
    pytest.importorskip("onnx")
    pytest.importorskip("onnxruntime")
    assert main(["export", "onnx", "--model", "tendon", "--out", str(tmp_path / "t.onnx")]) == 0
    path = str(tmp_path / "t.onnx")
    est = bench.bench_estimator(("light",), 1, threads=1, models=(path,),
                                backends=("torch", "onnxruntime"))
    assert est["file/torch"]["error"] == "torch does not run .onnx models"
    assert est["file/onnxruntime"]["fps"] > 0
    assert est["file/onnxruntime"]["precision"] == "float32"


def test_estimator_bench_refuses_a_checkpoint_that_does_not_load(tmp_path: Path) -> None:
    """A named checkpoint that fails to load is an error, not an untrained stand-in."""
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError):
        bench.bench_estimator(("light",), 1, threads=1, models=(str(bad),))


def test_a_short_soak_leaks_no_thread_or_file_and_bounds_memory() -> None:
    """The CI version of ``vpec bench soak``: 40 MakeContact runs in this process."""
    r = bench.soak(40, "spring", warmup=5, sample_every=20)
    assert r["outcomes"] == {"SUCCEEDED OK": 40}
    assert r["threads_started"] >= r["frames"] - 45 * 5, "a watchdog thread per command"
    assert r["growth"]["fds"] <= bench.SOAK_BOUNDS["fds"]
    assert r["growth"]["threads"] <= bench.SOAK_BOUNDS["threads"]
    assert r["growth"]["live_mb"] <= bench.SOAK_BOUNDS["live_mb"]
    assert r["within_bounds"] and len(r["samples"]) == 3


def test_the_soak_sees_a_leak(monkeypatch: pytest.MonkeyPatch) -> None:
    import os
    import threading

    kept: list[object] = []
    stop = threading.Event()

    def leaky(rig: str, seed: int) -> tuple[str, int]:
        kept.append(os.open(os.devnull, os.O_RDONLY))
        t = threading.Thread(target=stop.wait, daemon=True)
        t.start()
        return "SUCCEEDED OK", 1

    monkeypatch.setattr(bench, "_soak_run", leaky)
    try:
        r = bench.soak(4, "spring", warmup=1, sample_every=2)
    finally:
        stop.set()
        for fd in kept:
            os.close(fd)  # type: ignore[arg-type]
    assert r["growth"]["fds"] == 4 and r["growth"]["threads"] == 4
    assert not r["within_bounds"]


def test_bench_soak_cli(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "soak", "-n", "3"]) == 0
    out = capsys.readouterr().out
    assert "3 MakeContact runs on the spring rig" in out and "within bounds" in out
    with pytest.raises(SystemExit):
        main(["bench", "soak", "--rig", "moon"])


def test_rig_bench_runs_make_contact_on_the_fake_rig(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "rig", "-n", "2", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)["rig"]
    assert r["n"] == 2 and r["frames_per_run"] > 10 and "meets_target" in r


@pytest.mark.parametrize("gripper", ["tendon", "pneumatic"])
def test_the_bench_frame_shows_the_bundled_model_pressing(gripper: str) -> None:
    """On random pixels the bundled models press nothing, and the decoding would cost nothing."""
    from vpec_skills.registry import load_estimator

    frame, what = bench.bench_frame(gripper, 480, 384)
    assert "pressing" in what and frame.image.shape == (384, 480, 3)
    with load_estimator("vpecnet", model=gripper) as est:
        p = est.estimate(frame)
    assert p.force > 1.0 and 0 < (p.pressure > 0).mean() < 0.05
    assert bench.bench_frame(gripper, 320, 240)[1] == "random pixels"
