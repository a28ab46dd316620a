"""``vpec record`` with the opencv camera on a generated video and the replay sensor (and the
simulated camera and sensor once the sim provides them)."""

from __future__ import annotations

import importlib.util
import json
import signal
from pathlib import Path

import cv2
import numpy as np
import pytest
from killing import assert_frames_kept, finish, spawn_vpec, wait_for_lines, whole_records

from vpec_skills.cli.main import main
from vpec_skills.cli.record_cmd import load_rig
from vpec_skills.data.sequence import INDEX, CameraCalibration, SequenceReader, SequenceWriter
from vpec_skills.errors import InvalidInputError

W, H = 64, 48
N = 5


@pytest.fixture
def video(tmp_path: Path) -> Path:
    p = tmp_path / "cam.avi"
    w = cv2.VideoWriter(str(p), cv2.VideoWriter.fourcc(*"MJPG"), 10, (W, H))
    for i in range(N):
        w.write(np.full((H, W, 3), (40 * i, 0, 255 - 40 * i), np.uint8))
    w.release()
    return p


def _cal() -> CameraCalibration:
    K = np.array([[60.0, 0, 31.5], [0, 60.0, 23.5], [0, 0, 1]])
    return CameraCalibration(K=K, homography=np.array([[300.0, 0, 4], [0, 300.0, 3], [0, 0, 1]]),
                             width=W, height=H)


@pytest.fixture
def cal_file(tmp_path: Path) -> Path:
    p = tmp_path / "cal.json"
    p.write_text(json.dumps(_cal().to_json()))
    return p


@pytest.fixture
def pressure_seq(tmp_path: Path) -> Path:
    """A recorded sensor: N frames at 10 Hz starting at t = 0, a growing blob."""
    with SequenceWriter(tmp_path / "sensor", [_cal()], gripper="tendon") as w:
        for i in range(N):
            p = np.zeros((105, 185))
            p[40:50, 80:100] = 1.0 + i
            w.add([np.zeros((H, W, 3), np.uint8)], p, 0.1 * i)
    return tmp_path / "sensor"


def test_record_frames_json(
    tmp_path: Path, video: Path, cal_file: Path, pressure_seq: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    out = tmp_path / "rec"
    rc = main(["record", str(out), "--camera", "opencv", "--camera-option", f"source={video}",
               "--calibration", str(cal_file), "--sensor", "replay", "--sensor-option",
               f"path={pressure_seq}", "--frames", "4", "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["frames"] == 4 and doc["cameras"] == 1 and doc["status"] == "complete"
    assert doc["duration_s"] == pytest.approx(0.3)
    assert doc["fps"] == pytest.approx(10.0)
    assert doc["max_abs_skew_s"] == pytest.approx(0.0, abs=1e-9)
    assert doc["max_force_n"] == pytest.approx(4.0 * 1000 * 200 * 0.00125**2, rel=1e-3)
    seq = SequenceReader(out)
    assert seq.num_frames == 4 and seq.num_cameras == 1 and seq.gripper == "tendon"
    assert seq.timesteps == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert seq.pressure_kpa(2)[45, 90] == pytest.approx(3.0, rel=1e-3)
    img = seq.image(3, 0)
    assert img.shape == (H, W, 3) and img[..., 0].mean() > img[..., 2].mean()
    assert np.allclose(seq.calibration(0).homography, _cal().homography)
    assert seq.frame_info[1]["sensor_timestamp"] == pytest.approx(0.1)


def test_record_duration_with_rig(
    tmp_path: Path, video: Path, pressure_seq: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rig = tmp_path / "rig.yaml"
    rig.write_text(
        "cameras:\n"
        f"  - name: opencv\n    options: {{source: '{video}', camera_name: top}}\n"
        f"    calibration: '{tmp_path / 'cal.json'}'\n"
        f"sensor: {{name: replay, options: {{path: '{pressure_seq}'}}}}\n"
        "gripper: pneumatic\n"
    )
    (tmp_path / "cal.json").write_text(json.dumps(_cal().to_json()))
    out = tmp_path / "rec"
    assert main(["record", str(out), "--rig", str(rig), "--duration", "0.25"]) == 0
    assert "recorded 3 frames" in capsys.readouterr().err
    seq = SequenceReader(out)
    assert seq.num_frames == 3 and seq.gripper == "pneumatic"
    assert main(["record", str(out), "--rig", str(rig), "--frames", "1"]) == 1
    assert "--overwrite" in capsys.readouterr().err
    assert main(["record", str(out), "--rig", str(rig), "--frames", "2", "--overwrite"]) == 0
    assert SequenceReader(out).num_frames == 2


def test_record_needs_a_calibration(
    tmp_path: Path, video: Path, pressure_seq: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rc = main(["record", str(tmp_path / "rec"), "--camera", "opencv", "--camera-option",
               f"source={video}", "--sensor", "replay", "--sensor-option",
               f"path={pressure_seq}", "--frames", "2"])
    assert rc == 1
    assert "vpec calibrate" in capsys.readouterr().err
    assert not (tmp_path / "rec" / "metadata.json").exists()


def test_record_sensor_runs_out(
    tmp_path: Path, video: Path, cal_file: Path, pressure_seq: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    rc = main(["record", str(tmp_path / "rec"), "--camera", "opencv", "--camera-option",
               f"source={video}", "loop=true", "--calibration", str(cal_file), "--sensor",
               "replay", "--sensor-option", f"path={pressure_seq}", "--frames", "9"])
    assert rc == 1
    assert "ended after 5 frames" in capsys.readouterr().err
    assert SequenceReader(tmp_path / "rec").num_frames == 5


def test_rig_errors(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("cameras: []\n")
    with pytest.raises(InvalidInputError, match="cameras"):
        load_rig(bad)
    bad.write_text("cameras: [{options: {}}]\nsensor: replay\n")
    with pytest.raises(InvalidInputError, match="name"):
        load_rig(bad)


@pytest.mark.skipif(
    importlib.util.find_spec("vpec_sim") is None
    or importlib.util.find_spec("vpec_sim.camera") is None
    or importlib.util.find_spec("vpec_sim.sensor") is None,
    reason="the sim camera and sensor have not landed",
)
def test_record_sim_camera_and_sensor(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sim"
    rc = main(["record", str(out), "--driver", "sim", "--driver-option", "scene=tendon_sensor",
               "--camera", "sim", "--camera-option", "width=160", "height=128",
               "--sensor", "sim", "--frames", "3", "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["frames"] == 3
    seq = SequenceReader(out)
    assert seq.image(0, 0).shape == (128, 160, 3)
    assert seq.pressure_kpa(0).shape == (105, 185)


_SIM = ("--driver", "sim", "--driver-option", "scene=tendon_sensor", "--camera", "sim",
        "--camera-option", "width=160", "height=128", "--sensor", "sim")
needs_sim = pytest.mark.skipif(importlib.util.find_spec("mujoco") is None, reason="needs mujoco")


@pytest.mark.slow
@needs_sim
def test_a_recording_killed_outright_reads_to_its_last_frames(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """kill -9 after N frames: every frame the journal holds reads back; repair closes it.

    Every frame whose index line is whole when the process dies is in the repaired sequence,
    with the very image and pressure files the line names, and nothing else is.
    """
    out = tmp_path / "rec"
    proc = spawn_vpec("record", str(out), *_SIM, "--frames", "100000")
    seen = wait_for_lines(proc, out / INDEX, 15)
    proc.send_signal(signal.SIGKILL)
    proc.wait(120)
    assert not (out / "metadata.json").exists()
    records = whole_records(out / INDEX)
    assert len(records) >= seen
    seq = SequenceReader(out)
    assert not seq.closed and seq.num_frames == len(records) and seq.dropped_frames <= 1
    assert np.all(np.diff(seq.timesteps) > 0)
    for t in range(seq.num_frames):
        assert seq.image(t, 0).shape == (128, 160, 3)
        assert seq.pressure_kpa(t).shape == (105, 185)
    assert main(["data", "info", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["closed"] is False
    assert main(["data", "repair", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["closed"] is True and doc["frames"] == len(records)
    assert_frames_kept(out, records)
    assert json.loads((out / "metadata.json").read_text())["num_frames"] == len(records)
    assert sorted(p.name for p in out.iterdir()) == ["camera_0", "force", "metadata.json"]


def _signal_closes_the_recording(tmp_path: Path, sig: signal.Signals, code: int) -> None:
    """The first ``sig`` after 10 frames: exit ``code``, every frame already indexed kept.

    The records read just before the signal is sent are whole lines when it arrives, so each
    is in the closed sequence with its image and force files (issue 44: one was deleted).
    """
    out = tmp_path / "rec"
    proc = spawn_vpec("record", str(out), *_SIM, "--frames", "100000", "--json")
    wait_for_lines(proc, out / INDEX, 10)
    records = whole_records(out / INDEX)
    proc.send_signal(sig)
    rc, stdout, stderr = finish(proc)
    assert rc == code, stderr[-2000:]
    doc = json.loads(stdout)
    assert doc["status"] == "interrupted" and doc["signal"] == sig.name
    seq = SequenceReader(out)
    assert seq.closed and doc["frames"] == seq.num_frames >= len(records) >= 10
    assert_frames_kept(out, records)
    assert sorted(p.name for p in out.iterdir()) == ["camera_0", "force", "metadata.json"]


@pytest.mark.slow
@needs_sim
def test_sigterm_closes_the_recording_and_exits_143(tmp_path: Path) -> None:
    _signal_closes_the_recording(tmp_path, signal.SIGTERM, 143)


@pytest.mark.slow
@needs_sim
def test_sigint_closes_the_recording_and_exits_130(tmp_path: Path) -> None:
    _signal_closes_the_recording(tmp_path, signal.SIGINT, 130)
