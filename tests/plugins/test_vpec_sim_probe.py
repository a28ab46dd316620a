"""The skill probe: the gripper held in the air and pressed, an estimator's force against the
truth (phantom rate, miss rate, force error), its configuration checks and its command."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from vpec_sim.oracle import OracleEstimator
from vpec_sim.probe import ProbeConfig, format_summary, plot_probe, run_probe

from vpec_skills.cli.main import main
from vpec_skills.errors import InvalidInputError
from vpec_skills.interfaces import PressureEstimator
from vpec_skills.types import Frame, PressureImage

SMALL = {"heights_m": (0.01,), "forces_n": (2.0,), "surfaces": ("table",), "poses": 1,
         "views": (0, 2)}


class _Scaled(PressureEstimator):
    """The oracle's pressure times ``scale``, plus ``phantom_n`` spread over the frame."""

    def __init__(self, driver: Any, scale: float = 1.0, phantom_n: float = 0.0) -> None:
        self.oracle = OracleEstimator(driver)
        self.scale, self.phantom_n = scale, phantom_n

    def estimate(self, frame: Frame) -> PressureImage:
        p = self.oracle.estimate(frame)
        extra = self.phantom_n / float(p.pixel_area.sum())
        return PressureImage(p.pressure * self.scale + extra, p.homography, p.pixel_area,
                             p.timestamp, p.camera)


def test_the_oracle_reads_no_phantoms_and_the_true_force() -> None:
    res = run_probe(lambda d, c: OracleEstimator(d), ProbeConfig(**SMALL))  # type: ignore[arg-type]
    s = res.summary()
    assert s["frames"] == len(res.samples) == 2 * 2
    assert s["phantom_rate"] == 0.0 and s["miss_rate"] == 0.0
    assert s["force_error"] == pytest.approx(0.0, abs=0.01), "warping the truth into the image"
    air = [x for x in res.samples if x.kind == "air"]
    press = [x for x in res.samples if x.kind == "press"]
    assert all(0.007 < x.gap_m < 0.013 and x.true_n == 0.0 for x in air)
    assert all(x.gap_m < 0.002 and x.true_n >= 2.0 for x in press)
    row = s["per_force"]["2"]
    assert row["mean_estimate_n"] == pytest.approx(row["mean_true_n"], rel=0.01)
    assert "phantom rate 0.0%" in format_summary("oracle", res)


def test_phantoms_and_force_errors_are_counted() -> None:
    cfg = ProbeConfig(**SMALL)  # type: ignore[arg-type]
    res = run_probe(lambda d, c: _Scaled(d, scale=2.0, phantom_n=1.0), cfg)
    s = res.summary()
    assert s["phantom_rate"] == 1.0 and s["miss_rate"] == 0.0
    truth = np.array([x.true_n for x in res.samples if x.kind == "press"])
    assert s["force_error"] == pytest.approx(float(np.median((truth + 1.0) / truth)), rel=0.01)
    assert s["per_height"]["0.01"]["mean_estimate_n"] == pytest.approx(1.0, rel=1e-6)
    blind = run_probe(lambda d, c: _Scaled(d, scale=0.0), cfg).summary()
    assert blind["miss_rate"] == 1.0 and blind["force_error"] == pytest.approx(1.0)


@pytest.mark.parametrize("field, value", [
    ("heights_m", (0.01, -0.002)), ("forces_n", (3.0, 1.0)), ("forces_n", (0.0,)),
    ("surfaces", ("carpet",)), ("poses", 0), ("views", (7,)), ("contact_n", 0.0),
    ("gripper", "claw"),
])
def test_bad_configuration_is_refused_by_name(field: str, value: Any) -> None:
    with pytest.raises(InvalidInputError, match=field.split("_")[0]):
        ProbeConfig(**{field: value})


def test_command_writes_json_and_a_picture(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["sim", "probe", "--estimator", "oracle", "--poses", "1", "--heights", "0.01",
            "--forces", "2", "--views", "0", "--surfaces", "table", "--out", str(tmp_path),
            "--json"]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["summary"]["phantom_rate"] == 0.0 and doc["config"]["gripper"] == "tendon"
    saved = json.loads((tmp_path / "probe.json").read_text())
    assert len(saved["samples"]) == 2 and (tmp_path / "probe.png").stat().st_size > 10_000
    assert main(["sim", "probe", "--estimator", "oracle", "--heights", "-0.01"]) == 1
    assert "heights must be > 0" in capsys.readouterr().err
    assert main(["sim", "probe", "--estimator", "nosuch"]) != 0


def test_plot_draws_several_estimators(tmp_path: Path) -> None:
    cfg = ProbeConfig(**SMALL)  # type: ignore[arg-type]
    a = run_probe(lambda d, c: OracleEstimator(d), cfg)
    b = run_probe(lambda d, c: _Scaled(d, scale=1.5, phantom_n=0.5), cfg)
    out = plot_probe({"oracle": a, "scaled": b}, str(tmp_path / "p.png"))
    assert Path(out).stat().st_size > 10_000
