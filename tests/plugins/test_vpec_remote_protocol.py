"""The wire format: frames and pressure images survive the trip; bad messages are refused."""

from __future__ import annotations

import json

import numpy as np
import pytest
from vpec_fake.camera import FakeCamera
from vpec_fake.world import FakeWorld
from vpec_remote import protocol
from vpec_remote.protocol import ProtocolError

from vpec_skills.errors import InvalidInputError
from vpec_skills.types import Frame


def _frame() -> tuple[FakeWorld, Frame]:
    w = FakeWorld(lift=0.295, show_pressure=True)
    return w, FakeCamera(w).read()


def test_raw_frame_round_trip_is_exact() -> None:
    _w, frame = _frame()
    head, bufs = protocol.parse(protocol.encode_frame(frame, 7, "raw"))
    back = protocol.decode_frame(head, bufs)
    assert head["id"] == 7 and head["kind"] == "frame"
    assert (back.image == frame.image).all()
    assert back.timestamp == frame.timestamp
    assert back.homography is not None
    assert (back.homography == frame.homography).all()


def test_jpeg_frame_is_smaller_and_close() -> None:
    _w, frame = _frame()
    raw = protocol.encode_frame(frame, 1, "raw")
    jpg = protocol.encode_frame(frame, 1, "jpeg", quality=95)
    assert len(jpg[1]) < len(raw[1]) / 4
    back = protocol.decode_frame(*protocol.parse(jpg))
    diff = np.abs(back.image.astype(int) - frame.image.astype(int))
    assert diff.mean() < 2.0


def test_pressure_round_trip() -> None:
    w, frame = _frame()
    p = w.pressure(frame.timestamp)
    back = protocol.decode_pressure(*protocol.parse(protocol.encode_pressure(p, 3)))
    assert back.force == pytest.approx(p.force, rel=1e-6)
    assert back.timestamp == p.timestamp and back.force_std is None


@pytest.mark.parametrize("parts, match", [
    ([b"\x80not json"], "UTF-8 JSON"),
    ([b"[1, 2]"], "JSON object"),
    ([json.dumps({"v": 99, "kind": "frame", "id": 1}).encode()], "version"),
    ([json.dumps({"v": 1, "kind": "frame"}).encode()], "integer 'id'"),
    ([], "empty"),
])
def test_bad_headers_are_refused(parts: list[bytes], match: str) -> None:
    with pytest.raises(ProtocolError, match=match):
        protocol.parse(parts)


def test_oversized_message_is_refused() -> None:
    _w, frame = _frame()
    with pytest.raises(ProtocolError, match="over the"):
        protocol.parse(protocol.encode_frame(frame, 1, "raw"), max_bytes=1000)


def _head(**kw: object) -> dict[str, object]:
    return {"v": 1, "kind": "frame", "id": 1, "timestamp": 0.0, "encoding": "raw",
            "shape": [2, 2, 3], "homography": None, **kw}


@pytest.mark.parametrize("head, bufs", [
    (_head(shape=[2, 2]), [b"\0" * 12]),
    (_head(shape=[2, 2, 3]), [b"\0" * 11]),
    (_head(shape=[99999, 2, 3]), [b"\0" * 12]),
    (_head(encoding="png"), [b"\0" * 12]),
    (_head(encoding="jpeg"), [b"not a jpeg"]),
    (_head(timestamp="soon"), [b"\0" * 12]),
    (_head(homography=[[1, 2], [3, 4]]), [b"\0" * 12]),
])
def test_bad_frames_are_refused(head: dict[str, object], bufs: list[bytes]) -> None:
    with pytest.raises(ProtocolError):
        protocol.decode_frame(head, bufs)


def test_bad_pressure_is_refused() -> None:
    head = {"v": 1, "kind": "pressure", "id": 1, "timestamp": 0.0, "shape": [2, 2],
            "homography": np.eye(3).tolist()}
    with pytest.raises(ProtocolError):
        protocol.decode_pressure(head, [b"\0" * 16])


def test_unknown_encoding_to_send() -> None:
    _w, frame = _frame()
    with pytest.raises(InvalidInputError):
        protocol.encode_frame(frame, 1, "png")


def test_nothing_is_unpickled() -> None:
    import pickle

    evil = pickle.dumps({"v": 1, "kind": "hello", "id": 1})
    with pytest.raises(ProtocolError):
        protocol.parse([evil])
