"""Tests of the VPEC sequence format: write, read back, VPEC compatibility."""

from __future__ import annotations

import contextlib
import json
import pickle
import re
import shutil
import sys
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

import cv2
import numpy as np
import pytest

from vpec_skills.data import journal, sequence
from vpec_skills.data.sequence import (
    INDEX,
    SENSEL_PITCH,
    CameraCalibration,
    SequenceReader,
    SequenceWriter,
    counts_to_kpa,
    find_sequences,
    is_recording,
    is_sequence,
    kpa_to_counts,
    repair,
    sequence_info,
)
from vpec_skills.errors import InvalidInputError
from vpec_skills.pressure import warp_to_image

W, H = 96, 64


def _calibration(tilt: float = 0.3) -> CameraCalibration:
    K = np.array([[120.0, 0, W / 2], [0, 120.0, H / 2], [0, 0, 1]])
    R = cv2.Rodrigues(np.array([np.pi + tilt, 0.0, 0.0]))[0]
    centre = np.array([0.115, 0.065, 0.0])
    cam = centre + np.array([0.0, 0.4 * np.sin(tilt), 0.4 * np.cos(tilt)])
    t = -R @ cam
    return CameraCalibration.from_pose(K, R, t, W, H)


def _pressure(rng: np.random.Generator) -> np.ndarray:
    p = np.zeros((105, 185))
    r, c = rng.integers(20, 80), rng.integers(20, 160)
    p[r - 5 : r + 5, c - 8 : c + 8] = rng.uniform(1, 40)
    return p


def _write(path: Path, n: int = 3) -> tuple[list[np.ndarray], list[np.ndarray]]:
    rng = np.random.default_rng(0)
    imgs, press = [], []
    cals = [_calibration(0.3), _calibration(0.5)]
    with SequenceWriter(path, cals, "tendon", extra={"action": "slide"}) as w:
        for t in range(n):
            frame_imgs = [np.full((H, W, 3), (40 * t, 100, 200 - 30 * c), np.uint8) for c in (0, 1)]
            p = _pressure(rng)
            assert w.add(frame_imgs, p, 0.1 * t, info={"force": float(t)}) == t
            imgs.append(frame_imgs[0])
            press.append(p)
    return imgs, press


def test_counts_round_trip() -> None:
    kpa = np.array([0.0, 0.369, 10.0])
    assert np.allclose(counts_to_kpa(kpa_to_counts(kpa)), kpa)
    assert counts_to_kpa(1.0) == pytest.approx(1 / 1736 / SENSEL_PITCH**2 / 1000)


def test_write_read_round_trip(tmp_path: Path) -> None:
    imgs, press = _write(tmp_path / "seq")
    r = SequenceReader(tmp_path / "seq")
    assert (r.num_frames, r.num_cameras, r.gripper) == (3, 2, "tendon")
    assert r.timesteps == pytest.approx([0.0, 0.1, 0.2])
    assert r.extra == {"action": "slide"}
    assert r.frame_info[2] == {"force": 2.0}
    for t in range(3):
        assert np.allclose(r.pressure_kpa(t), press[t], atol=1e-4)
        assert np.abs(r.image(t, 0).astype(int) - imgs[t].astype(int)).max() <= 3
    sf = r.sensor_frame(1)
    assert sf.pressure.shape == (105, 185)
    assert sf.force == pytest.approx(press[1].sum() * 1000 * SENSEL_PITCH**2, rel=1e-5)
    f = r.frame(1, 1)
    assert f.timestamp == pytest.approx(0.1) and f.camera == "camera_1"
    assert f.homography is not None
    assert np.allclose(f.homography, _calibration(0.5).homography)
    assert f.intrinsics is not None and f.intrinsics.width == W


def test_metadata_is_vpec_compatible(tmp_path: Path) -> None:
    _, press = _write(tmp_path / "seq")
    meta = json.loads((tmp_path / "seq" / "metadata.json").read_text())
    assert meta["num_cameras"] == 2 and meta["num_frames"] == 3 and len(meta["timesteps"]) == 3
    c0 = meta["camera_calibrations"]["0"]
    for key in ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "homography", "imgpts"):
        assert key in c0
    # VPEC warps the kPa array itself with the sensel homography: it must equal our warp.
    with open(tmp_path / "seq" / "force" / "00000.pkl", "rb") as f:
        counts = pickle.load(f)
    kpa = counts / 1736 / 0.00125**2 / 1000
    vpec = cv2.warpPerspective(kpa.astype(np.float32), np.array(c0["homography"]), (W, H))
    ours = warp_to_image(press[0], SENSEL_PITCH, _calibration(0.3).homography, W, H)
    assert ours.max() > 1.0
    assert np.allclose(vpec, ours, atol=1e-3)


def test_calibration_json_round_trip() -> None:
    cal = _calibration()
    back = CameraCalibration.from_json(json.loads(json.dumps(cal.to_json())))
    assert np.allclose(back.homography, cal.homography)
    assert back.R is not None and cal.R is not None
    assert np.allclose(back.R, cal.R)
    # A VPEC-style entry with only the sensel homography gives the same surface homography.
    vpec_only = {k: v for k, v in cal.to_json().items() if k not in ("surface_homography", "K")}
    assert np.allclose(CameraCalibration.from_json(vpec_only).homography, cal.homography)


def test_unfinished_and_bad_input(tmp_path: Path) -> None:
    w = SequenceWriter(tmp_path / "a", [_calibration()], "pneumatic")
    w.add([np.zeros((H, W, 3), np.uint8)], np.zeros((105, 185)), 0.0)
    assert find_sequences(tmp_path) == []
    unfinished = SequenceReader(tmp_path / "a")
    assert not unfinished.closed and len(unfinished) == 1
    with pytest.raises(InvalidInputError, match=r"metadata\.json"):
        SequenceReader(tmp_path / "nothing")
    with pytest.raises(InvalidInputError, match="1 images"):
        w.add([], np.zeros((105, 185)), 0.1)
    with pytest.raises(InvalidInputError, match="shape"):
        w.add([np.zeros((H, W, 3), np.uint8)], np.zeros((10, 10)), 0.1)
    with pytest.raises(InvalidInputError, match="calibration says"):
        w.add([np.zeros((H + 1, W, 3), np.uint8)], np.zeros((105, 185)), 0.1)
    w.close()
    assert find_sequences(tmp_path) == [tmp_path / "a"]
    r = SequenceReader(tmp_path / "a")
    assert r.gripper == "pneumatic"
    with pytest.raises(InvalidInputError, match="out of range"):
        r.image(5, 0)


def test_reads_vpec_rig_extrinsics(tmp_path: Path) -> None:
    seq = tmp_path / "stretch" / "lower_1"
    (seq / "camera_0").mkdir(parents=True)
    (seq / "force").mkdir()
    mvm = np.eye(4)
    mvm[:3, :3] = cv2.Rodrigues(np.array([-1.9, 0.0, 0.0]))[0]
    mvm[:3, 3] = [-100.0, -80.0, 500.0]
    cal = {"fx": 900.0, "fy": 900.0, "cx": 960.0, "cy": 540.0, "ModelViewMatrix": mvm.tolist()}
    cal.update({k: 0.0 for k in ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")})
    meta = {"num_cameras": 1, "num_frames": 1, "timesteps": [0.0],
            "camera_calibrations": {"0": cal}}
    (seq / "metadata.json").write_text(json.dumps(meta))
    cv2.imwrite(str(seq / "camera_0" / "00000.jpg"), np.zeros((1080, 1920, 3), np.uint8))
    with open(seq / "force" / "00000.pkl", "wb") as f:
        pickle.dump(np.ones((105, 185)) * 1736 * 0.00125**2, f)
    r = SequenceReader(seq)
    assert r.gripper == "tendon"
    assert np.allclose(r.pressure_kpa(0), 0.001)
    assert r.frame(0, 0).homography is not None


@pytest.mark.parametrize(
    ("h", "named"),
    [(np.zeros((3, 3)), "H[2, 2] = 0"), (np.eye(2), "3 x 3"),
     (np.full((3, 3), np.nan), "not finite")],
)
def test_a_degenerate_homography_is_refused_by_name(h: np.ndarray, named: str) -> None:
    """A homography that cannot be normalised is refused before it becomes NaNs."""
    entry = {"K": np.eye(3).tolist(), "dist": [0.0] * 5, "homography": h.tolist(),
             "width": 64, "height": 48}
    with pytest.raises(InvalidInputError, match=re.escape(named)):
        CameraCalibration.from_json(entry)


class _Touch:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, ...]:
        import os

        return (os.system, (f"touch {self.marker}",))


def test_a_code_running_pickle_in_a_sequence_is_refused(tmp_path: Path) -> None:
    """A downloaded sequence whose force frame would run code is refused, and nothing runs."""
    _write(tmp_path / "seq")
    marker = tmp_path / "ran"
    with open(tmp_path / "seq" / "force" / "00001.pkl", "wb") as f:
        pickle.dump(_Touch(marker), f, protocol=2)
    r = SequenceReader(tmp_path / "seq")
    assert r.pressure_kpa(0).shape == (105, 185)
    with pytest.raises(InvalidInputError, match=r"force/00001\.pkl.*refused global"):
        r.pressure_kpa(1)
    with pytest.raises(InvalidInputError, match="refused global"):
        r.sensor_frame(1)
    assert not marker.exists()


@pytest.mark.parametrize("protocol", [2, 3, 4, 5])
def test_vpec_frames_pickled_by_python3_load(tmp_path: Path, protocol: int) -> None:
    _write(tmp_path / "seq", n=1)
    counts = np.arange(105 * 185, dtype=np.float64).reshape(105, 185)
    with open(tmp_path / "seq" / "force" / "00000.pkl", "wb") as f:
        pickle.dump(counts, f, protocol=protocol)
    kpa = SequenceReader(tmp_path / "seq").pressure_kpa(0)
    assert np.allclose(kpa, counts_to_kpa(counts))


def test_the_writer_writes_what_vpec_reads(tmp_path: Path) -> None:
    """VPEC's own reader: ``pickle.load`` of each force frame and metadata.json; no journal."""
    _, press = _write(tmp_path / "seq")
    names = sorted(p.name for p in (tmp_path / "seq").iterdir())
    assert names == ["camera_0", "camera_1", "force", "metadata.json"]
    for t, p in enumerate(press):
        with open(tmp_path / "seq" / "force" / f"{t:05d}.pkl", "rb") as f:
            counts = pickle.load(f)
        assert counts.dtype == np.float32
        assert np.allclose(counts_to_kpa(counts), p, rtol=1e-5, atol=1e-6)


def _killed(path: Path, n: int) -> SequenceWriter:
    """A recording left as a killed process leaves it: frames written, never closed."""
    rng = np.random.default_rng(1)
    w = SequenceWriter(path, [_calibration()], "tendon", extra={"take": 1})
    for t in range(n):
        w.add([np.full((H, W, 3), 10 * t, np.uint8)], _pressure(rng), 0.1 * t, info={"i": t})
    return w


def test_a_recording_never_closed_reads_to_its_last_frame(tmp_path: Path) -> None:
    _killed(tmp_path / "k", 5)
    assert not is_sequence(tmp_path / "k") and is_recording(tmp_path / "k")
    r = SequenceReader(tmp_path / "k")
    assert not r.closed and r.num_frames == 5 and r.dropped_frames == 0
    assert r.timesteps == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    assert r.frame_info[4] == {"i": 4} and r.extra == {"take": 1} and r.gripper == "tendon"
    assert r.image(4, 0)[0, 0, 0] == pytest.approx(40, abs=2)
    assert r.pressure_kpa(4).shape == (105, 185)


def test_a_half_written_last_frame_is_dropped(tmp_path: Path) -> None:
    seq = tmp_path / "k"
    _killed(seq, 4)
    index = seq / INDEX
    text = index.read_text()
    index.write_text(text[: len(text) - 40])
    assert SequenceReader(seq).num_frames == 3
    assert SequenceReader(seq).dropped_frames == 1
    (seq / "camera_0" / "00002.jpg").write_bytes(b"\xff\xd8 torn")
    r = SequenceReader(seq)
    assert r.num_frames == 2 and r.dropped_frames == 2


def test_a_frame_interrupted_while_written_leaves_no_file(tmp_path: Path) -> None:
    w = _killed(tmp_path / "k", 2)

    def boom(*_: object, **__: object) -> None:
        raise KeyboardInterrupt

    w._journal.append = boom  # type: ignore[method-assign]
    with pytest.raises(KeyboardInterrupt):
        w.add([np.zeros((H, W, 3), np.uint8)], np.zeros((105, 185)), 0.5)
    assert not (tmp_path / "k" / "camera_0" / "00002.jpg").exists()
    assert not (tmp_path / "k" / "force" / "00002.pkl").exists()
    assert w.num_frames == 2


def test_repair_makes_a_killed_recording_a_sequence(tmp_path: Path) -> None:
    seq = tmp_path / "k"
    _killed(seq, 4)
    (seq / "force" / "00004.pkl.tmp").write_bytes(b"half")
    (seq / "camera_0" / "00004.jpg").write_bytes(b"orphan")
    before = sequence_info(seq)
    assert before["closed"] is False and before["frames"] == 4
    out = repair(seq)
    assert out["changed"] is True and out["closed"] is True and out["frames"] == 4
    assert out["repaired"]["frames_kept"] == 4
    meta = json.loads((seq / "metadata.json").read_text())
    assert meta["num_frames"] == 4 and len(meta["timesteps"]) == 4
    assert sorted(p.name for p in seq.iterdir()) == ["camera_0", "force", "metadata.json"]
    assert sorted(p.name for p in (seq / "force").iterdir())[-1] == "00003.pkl"
    assert not (seq / "camera_0" / "00004.jpg").exists()
    assert repair(seq)["changed"] is False
    assert find_sequences(tmp_path) == [seq]


def test_an_exception_leaves_the_recording_unfinished_but_readable(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError), SequenceWriter(tmp_path / "e", [_calibration()],
                                                      "tendon") as w:
        w.add([np.zeros((H, W, 3), np.uint8)], np.zeros((105, 185)), 0.0)
        raise RuntimeError("driver died")
    r = SequenceReader(tmp_path / "e")
    assert not r.closed and r.num_frames == 1
    assert sequence_info(tmp_path / "e")["closed"] is False


def test_writing_over_a_finished_sequence_unfinishes_it_until_closed(tmp_path: Path) -> None:
    _write(tmp_path / "seq", n=3)
    w = _killed(tmp_path / "seq", 1)
    assert not is_sequence(tmp_path / "seq")
    assert SequenceReader(tmp_path / "seq").num_frames == 1
    w.close()
    assert SequenceReader(tmp_path / "seq").closed


_WRITER_CODE = {sequence.__file__, journal.__file__}
_PURE = {"_check_frame", "_encode", "_jsonable", "metadata"}
"""Writer functions that touch no file: a signal inside them is one before the frame's files."""


class _SignalAt:
    """Raise ``KeyboardInterrupt`` before the ``n``-th bytecode the writer runs.

    That is what the first SIGINT or SIGTERM does in a ``vpec`` command (its handler raises at
    the next bytecode of the main thread), here at a chosen instant. Before raising it notes the
    whole lines of the journal and copies the folder as it stands (what ``kill -9`` at that
    instant would leave on disk).
    """

    def __init__(self, n: int, seq: Path, snapshot: Path) -> None:
        self.n, self.seq, self.snapshot = n, seq, snapshot
        self.count = 0
        self.lines: int | None = None

    def _call(self, frame: FrameType, event: str, arg: Any) -> Any:
        code = frame.f_code
        if code.co_filename in _WRITER_CODE and code.co_name not in _PURE:
            frame.f_trace_opcodes = True
            return self._opcode
        return None

    def _opcode(self, frame: FrameType, event: str, arg: Any) -> Any:
        if event == "opcode":
            self.count += 1
            if self.count == self.n:
                self.lines = (self.seq / INDEX).read_bytes().count(b"\n")
                shutil.copytree(self.seq, self.snapshot)
                raise KeyboardInterrupt
        return self._opcode

    def __enter__(self) -> _SignalAt:
        sys.settrace(self._call)
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        sys.settrace(None)


def _frame(t: int) -> tuple[list[np.ndarray], np.ndarray]:
    p = np.zeros((105, 185))
    p[40:50, 80:100] = 5.0 * (t + 1)
    return [np.full((H, W, 3), 60 * (t + 1), np.uint8)], p


def _holds_exactly(seq: Path, n: int) -> None:
    """``seq`` is a closed sequence of frames 0..n-1, each image and pressure whole, no more."""
    r = SequenceReader(seq)
    assert r.closed and r.num_frames == n and r.timesteps == pytest.approx([0.1 * t
                                                                             for t in range(n)])
    assert sorted(p.name for p in seq.iterdir()) == ["camera_0", "force", "metadata.json"]
    for folder, ext in (("camera_0", "jpg"), ("force", "pkl")):
        assert sorted(p.name for p in (seq / folder).iterdir()) == [f"{t:05d}.{ext}"
                                                                     for t in range(n)]
    for t in range(n):
        imgs, p = _frame(t)
        assert r.image(t, 0).mean() == pytest.approx(imgs[0].mean(), abs=2)
        assert np.allclose(r.pressure_kpa(t), p, rtol=1e-5, atol=1e-6)
        assert r.frame_info[t] == {"t": t}


@pytest.mark.slow
def test_a_signal_at_any_instant_keeps_every_frame_whose_index_line_is_whole(
    tmp_path: Path,
) -> None:
    """Issue 44: a SIGTERM inside the journal's fsync deleted a frame already in the index.

    The signal is raised at every bytecode of ``add`` in turn (the journal synced on every
    frame, so its fsyncs are among them). Closed after the signal (Ctrl-C, SIGTERM), the
    sequence holds exactly the frames whose index line was whole at that instant, each with
    its image and pressure files, and nothing of a frame whose line was not; the folder as a
    ``kill -9`` at that instant left it holds the same frames once ``repair`` closes it.
    """
    n = 1
    while True:
        seq, snap = tmp_path / f"s{n}", tmp_path / f"k{n}"
        w = SequenceWriter(seq, [_calibration()], "tendon", sync_every=0.0)
        w.add(*_frame(0), 0.0, info={"t": 0})
        signal_at = _SignalAt(n, seq, snap)
        with signal_at, contextlib.suppress(KeyboardInterrupt):
            w.add(*_frame(1), 0.1, info={"t": 1})
        if signal_at.lines is None:
            break
        assert w.num_frames == signal_at.lines, f"signal at bytecode {n}"
        w.close()
        _holds_exactly(seq, signal_at.lines)
        assert repair(snap)["frames"] == signal_at.lines, f"kill -9 at bytecode {n}"
        _holds_exactly(snap, signal_at.lines)
        shutil.rmtree(seq)
        shutil.rmtree(snap)
        n += 1
    assert n > 100 and w.num_frames == 2
