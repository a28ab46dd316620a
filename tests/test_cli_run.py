"""Tests of ``vpec run`` (vpec_skills.cli.run_cmd) in the simulated world."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import cv2
import numpy as np
import pytest
from killing import finish, spawn_vpec, wait_for_lines

from vpec_skills.cli.base import parse_options
from vpec_skills.cli.main import main
from vpec_skills.cli.run_cmd import TELEMETRY_JOURNAL, default_scene, load_rig, read_telemetry
from vpec_skills.errors import InvalidInputError

pytest.importorskip("mujoco")


def test_parse_options_and_rig(tmp_path: Path) -> None:
    assert parse_options(["a=1", "b=x", "c=[1, 2]", "d=true"]) == {
        "a": 1, "b": "x", "c": [1, 2], "d": True,
    }
    with pytest.raises(InvalidInputError, match="key=value"):
        parse_options(["oops"])
    rig = tmp_path / "rig.yaml"
    rig.write_text("driver: {name: sim, options: {seed: 3}}\nestimator: oracle\n")
    specs = load_rig(rig)
    assert specs["driver"] is not None and specs["driver"].options == {"seed": 3}
    assert specs["estimator"] is not None and specs["estimator"].name == "oracle"
    rig.write_text("drivr: sim\n")
    with pytest.raises(InvalidInputError, match="unknown key"):
        load_rig(rig)


def test_default_scenes_put_the_object_near_the_robot() -> None:
    sc = default_scene("grasp", "washer")
    assert sc["objects"][0]["kind"] == "washer"
    assert abs(sc["objects"][0]["x"] - sc["robot"]["x"]) < 0.05
    assert 0.015 <= sc["objects"][0]["y"] - sc["robot"]["y"] <= 0.045
    assert default_scene("grasp", "tape_roll")["robot"]["gripper"] > 0.036 + 0.02


@pytest.mark.slow
def test_the_detector_finds_every_kind_in_its_default_grasp_scene() -> None:
    from vpec_skills.experiments.common import TABLE_II
    from vpec_skills.registry import load_camera, load_detector, load_driver
    from vpec_skills.types import apply_homography

    for kind in TABLE_II:
        drv = load_driver("sim", scene=default_scene("grasp", kind), seed=0)
        with drv, load_camera("sim", driver=drv, view=0) as cam:
            frame = cam.read()
            x, y, *_ = drv.ground_truth().objects[kind]  # type: ignore[attr-defined]
        assert frame.homography is not None
        true = apply_homography(frame.homography, [[x, y]])[0]
        dets = load_detector("color", preset=kind).detect(frame)
        assert dets, kind
        off = float(np.hypot(dets[0].centroid[0] - true[0], dets[0].centroid[1] - true[1]))
        assert off < 16.0, (kind, off)  # a 13 mm tall cap or roll shows its top, 13 px up


def test_a_grasp_that_finds_nothing_points_to_the_detector_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    rc = main(["run", "grasp", "--driver", "sim", "--estimator", "oracle", "--object", "penny",
               "--detector-opt", "ranges=[[[90,250,250],[91,255,255]]]", "--out", str(out),
               "--no-video", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert rc == 1 and doc["reason"] == "NO_OBJECT"
    assert "[90, 250, 250]-[91, 255, 255]" in doc["message"]
    assert "no pixels of that colour" in doc["message"]
    assert any("--detector-opt" in n for n in doc["notes"])


@pytest.mark.slow
def test_run_make_contact_writes_a_run_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    rc = main(["run", "make-contact", "--driver", "sim", "--estimator", "oracle", "--force", "2",
               "--out", str(out), "--json", "--no-video"])
    doc = json.loads(capsys.readouterr().out)
    assert rc == 0 and doc["status"] == "SUCCEEDED"
    assert abs(doc["ground_truth"]["force"] - 2.0) <= 0.3
    assert doc["plugins"]["estimator"] == "oracle"
    assert doc["estimator_backend"] is None, "the oracle runs no network"
    assert doc["control_period_s"] == pytest.approx(1 / 30), "the sim's default control rate"
    for name in ("result.json", "telemetry.json", "telemetry.csv", "force.png",
                 "still_first.png"):
        assert (out / name).exists(), name
    rows = json.loads((out / "telemetry.json").read_text())
    assert rows and "gt_force" in rows[0]
    header = (out / "telemetry.csv").read_text().splitlines()[0]
    assert "force" in header and "gt_force" in header


@pytest.mark.slow
def test_run_with_a_timeout_reports_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["run", "make-contact", "--timeout", "0.5", "--estimator", "oracle",
               "--out", str(tmp_path / "r"), "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert rc == 1 and doc["reason"] == "TIMEOUT"
    assert (tmp_path / "r" / "overlay.mp4").stat().st_size > 0


def test_the_default_estimator_reports_where_its_network_ran(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc = main(["run", "make-contact", "--timeout", "0.3", "--out", str(tmp_path / "r"),
               "--no-video"])
    out = capsys.readouterr().out
    doc = json.loads((tmp_path / "r" / "result.json").read_text())
    if doc["plugins"]["estimator"] != "vpecnet":
        pytest.skip("no bundled vpecnet model here")
    assert rc == 1 and doc["estimator_backend"] in ("torch", "onnxruntime", "openvino")
    assert f"estimator: vpecnet on {doc['estimator_backend']}" in out


def _vpecnet_fails(monkeypatch: pytest.MonkeyPatch, exc: Exception) -> None:
    import vpec_skills.registry as registry

    real = registry.load_estimator

    def load(name: str, **opts: object) -> object:
        if name == "vpecnet":
            raise exc
        return real(name, **opts)

    monkeypatch.setattr(registry, "load_estimator", load)


def test_the_default_estimator_falls_back_to_the_oracle_only_without_a_model(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """No bundled model (or no vpecnet plugin): the oracle runs and the run says so. A model
    that is there but fails to load is an error, not a silent switch to exact pressure."""
    from vpec_skills.errors import CheckpointError, CheckpointNotFoundError

    _vpecnet_fails(monkeypatch, CheckpointNotFoundError("checkpoint t.pt does not exist"))
    rc = main(["run", "make-contact", "--timeout", "0.3", "--out", str(tmp_path / "a"),
               "--no-video"])
    doc = json.loads((tmp_path / "a" / "result.json").read_text())
    assert rc == 1 and doc["plugins"]["estimator"] == "oracle"
    assert any("using the oracle estimator" in n for n in doc["notes"])
    capsys.readouterr()

    _vpecnet_fails(monkeypatch, CheckpointError("checkpoint tendon_light.pt is corrupt"))
    rc = main(["run", "make-contact", "--timeout", "0.3", "--out", str(tmp_path / "b"),
               "--no-video"])
    err = capsys.readouterr().err
    assert rc == 1 and "failed to load" in err and "is corrupt" in err
    assert "--estimator oracle" in err


def test_bad_arguments(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["run", "make-contact", "--driver-opt", "seed=1", "--driver", "nosuch",
               "--camera", "sim", "--out", str(tmp_path / "x")])
    assert rc == 1
    assert "nosuch" in capsys.readouterr().err
    rc = main(["run", "make-contact", "--estimator-opt", "a=1", "--out", str(tmp_path / "y")])
    assert rc == 1
    assert "--estimator-opt given without --estimator" in capsys.readouterr().err


def test_run_takes_any_parameter_of_the_skill(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc = main(["run", "make-contact", "--driver", "fake", "--camera", "fake", "--estimator",
               "fake", "--param", "settle_time=0.2", "--param", "force_params={controller: pi}",
               "--no-video", "--out", str(tmp_path / "r"), "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert rc == 0 and doc["status"] == "SUCCEEDED", doc["message"]
    assert doc["metrics"]["controller"] == "pi"


def test_an_unknown_skill_or_parameter_is_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["run", "sweep", "--out", str(tmp_path / "x")]) == 1
    err = capsys.readouterr().err
    assert "no skill plugin named 'sweep'; available: " in err and "grasp, make-contact" in err
    assert main(["run", "make-contact", "--driver", "fake", "--camera", "fake", "--estimator",
                 "fake", "--param", "speed=1", "--out", str(tmp_path / "y")]) == 1
    assert "MakeContactParams has no parameter(s) ['speed']" in capsys.readouterr().err


_RUN = ("run", "make-contact", "--estimator", "oracle", "--force", "3", "--max-force", "8")


@pytest.mark.slow
def test_a_run_killed_outright_keeps_its_telemetry(tmp_path: Path) -> None:
    """kill -9 after N frames: the telemetry journal reads back every row it held."""
    out = tmp_path / "run"
    proc = spawn_vpec(*_RUN, "--out", str(out), "--no-video")
    seen = wait_for_lines(proc, out / TELEMETRY_JOURNAL, 12)
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    rows, complete = read_telemetry(out)
    assert not complete and len(rows) >= seen
    assert [r["t"] for r in rows] == sorted(r["t"] for r in rows)
    assert all("force" in r and "lift" in r for r in rows)
    assert not (out / "result.json").exists()


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_interrupted_run_stops_and_keeps_what_it_has(
    tmp_path: Path, sig: int, code: int
) -> None:
    out = tmp_path / "run"
    args = [*_RUN, "--out", str(out), "--json"]
    if sig == signal.SIGTERM:
        args.append("--no-video")
    proc = spawn_vpec(*args)
    seen = wait_for_lines(proc, out / TELEMETRY_JOURNAL, 12)
    proc.send_signal(sig)
    rc, stdout, _ = finish(proc)
    assert rc == code
    doc = json.loads(stdout)
    assert (doc["status"], doc["reason"]) == ("CANCELLED", "INTERRUPTED")
    assert json.loads((out / "result.json").read_text())["reason"] == "INTERRUPTED"
    assert any(signal.Signals(sig).name in n for n in doc["notes"])
    rows, complete = read_telemetry(out)
    assert complete and len(rows) >= seen
    assert (out / "force.png").exists() and not (out / TELEMETRY_JOURNAL).exists()
    if sig == signal.SIGINT:
        cap = cv2.VideoCapture(str(out / "overlay.mp4"))
        assert cap.get(cv2.CAP_PROP_FRAME_COUNT) >= seen - 1, "the video so far is kept"
        cap.release()


def test_grasp_on_the_fake_rig_gives_the_detector_the_driver(tmp_path: Path) -> None:
    out = tmp_path / "run"
    code = main(["run", "grasp", "--driver", "fake", "--camera", "fake", "--estimator", "fake",
                 "--detector", "fake", "--force", "2", "--no-video", "--out", str(out)])
    assert code == 0
    result = json.loads((out / "result.json").read_text())
    assert result["status"] == "SUCCEEDED", result["message"]


def test_a_grasp_whose_detector_fails_to_load_is_an_error_naming_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "vpec_color.detector", None)
    rc = main(["run", "grasp", "--driver", "sim", "--estimator", "oracle", "--object", "penny",
               "--out", str(tmp_path / "run"), "--no-video"])
    assert rc == 1 and "'color'" in capsys.readouterr().err


def test_the_context_runs_at_the_sim_worlds_control_rate() -> None:
    from types import SimpleNamespace

    from vpec_skills.cli.run_cmd import _control_rate

    assert _control_rate(SimpleNamespace(world=SimpleNamespace(control_rate=12.0))) == 12.0
    assert _control_rate(SimpleNamespace()) is None
