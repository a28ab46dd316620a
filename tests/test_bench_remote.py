"""The served-estimator benchmark (figures are reported by ``vpec bench remote``, not asserted)."""

from __future__ import annotations

import json

import pytest

from vpec_skills.bench_remote import bench_frame, served
from vpec_skills.cli.main import main
from vpec_skills.errors import EstimatorError
from vpec_skills.registry import load_estimator


def test_bench_frame_carries_two_patches() -> None:
    f = bench_frame(200, 100)
    assert f.size == (200, 100) and f.homography is not None
    assert load_estimator("fake").estimate(f).force > 0


def test_remote_bench_cli(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "remote", "-n", "3", "--width", "160", "--height", "120",
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["local"]["n"] == 3 and doc["estimator"] == "fake"
    assert doc["jpeg"]["frame_bytes"] < doc["raw"]["frame_bytes"]
    assert {"added_p50_ms", "added_p90_ms"} <= set(doc["raw"])


def test_a_server_that_does_not_start_is_a_clear_error() -> None:
    with pytest.raises(EstimatorError, match="did not start"), served("nosuch", {}):
        pass
