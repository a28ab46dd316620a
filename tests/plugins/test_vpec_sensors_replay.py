"""The replay sensor over a VPEC sequence written by SequenceWriter."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from vpec_sensors.replay import ReplaySensor

from vpec_skills.data.sequence import CameraCalibration, SequenceWriter
from vpec_skills.errors import SensorError
from vpec_skills.registry import load_sensor


@pytest.fixture
def seq(tmp_path: Path) -> Path:
    cal = CameraCalibration(K=np.diag([50.0, 50.0, 1.0]), homography=np.eye(3) * 100 + np.diag(
        [0, 0, -99.0]), width=8, height=6)
    with SequenceWriter(tmp_path / "s", [cal], gripper="tendon") as w:
        for i in range(3):
            p = np.zeros((105, 185))
            p[50, 90] = 2.0 * (i + 1)
            w.add([np.zeros((6, 8, 3), np.uint8)], p, 1.0 + 0.1 * i)
    return tmp_path / "s"


def test_replays_in_order_in_pascal(seq: Path) -> None:
    with ReplaySensor(seq) as s:
        assert s.num_frames == 3
        frames = [s.read() for _ in range(3)]
        with pytest.raises(SensorError, match="ended after 3"):
            s.read()
    assert [f.timestamp for f in frames] == pytest.approx([1.0, 1.1, 1.2])
    assert frames[1].pressure.shape == (105, 185)
    assert frames[1].pressure[50, 90] == pytest.approx(4000.0, rel=1e-3)
    assert frames[2].force == pytest.approx(6000.0 * 0.00125**2, rel=1e-3)


def test_loop_and_start(seq: Path) -> None:
    with ReplaySensor(seq, loop=True, start=1) as s:
        ts = [s.read().timestamp for _ in range(4)]
    assert ts == pytest.approx([1.1, 1.2, 1.3, 1.4])


def test_errors(tmp_path: Path, seq: Path) -> None:
    with pytest.raises(SensorError, match=r"metadata\.json"):
        ReplaySensor(tmp_path / "nothing").read()
    with pytest.raises(SensorError, match="start frame"):
        ReplaySensor(seq, start=7).open()


def test_registry(seq: Path) -> None:
    assert isinstance(load_sensor("replay", path=str(seq)), ReplaySensor)


class _Touch:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, ...]:
        import os

        return (os.system, (f"touch {self.marker}",))


def test_a_replayed_frame_that_would_run_code_is_refused(seq: Path, tmp_path: Path) -> None:
    import pickle

    marker = tmp_path / "ran"
    (seq / "force" / "00001.pkl").write_bytes(pickle.dumps(_Touch(marker), protocol=4))
    with ReplaySensor(seq) as s:
        s.read()
        with pytest.raises(SensorError, match=r"00001\.pkl.*refused global"):
            s.read()
    assert not marker.exists()
