"""The server answers frames, refuses bad messages and keeps serving, and drops backlog."""

from __future__ import annotations

import threading
from collections.abc import Iterator

import pytest
import zmq
from vpec_fake.camera import FakeCamera
from vpec_fake.estimator import FakeEstimator
from vpec_fake.world import FakeWorld
from vpec_remote import protocol
from vpec_remote.server import EstimatorServer

from vpec_skills.interfaces import PressureEstimator
from vpec_skills.types import Frame, PressureImage


class _Broken(PressureEstimator):
    def estimate(self, frame: Frame) -> PressureImage:
        raise RuntimeError("out of GPU memory")


def _serving(est: PressureEstimator) -> Iterator[tuple[EstimatorServer, zmq.Socket[bytes]]]:
    server = EstimatorServer(est, "tcp://127.0.0.1:*", "fake", max_bytes=2**20)
    stop = threading.Event()
    thread = threading.Thread(target=server.serve, args=(stop,), daemon=True)
    thread.start()
    ctx: zmq.Context[zmq.Socket[bytes]] = zmq.Context()
    sock = ctx.socket(zmq.DEALER)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.RCVTIMEO, 10_000)
    sock.connect(server.address)
    try:
        yield server, sock
    finally:
        sock.close()
        ctx.term()
        stop.set()
        thread.join()
        server.close()


@pytest.fixture
def served() -> Iterator[tuple[EstimatorServer, zmq.Socket[bytes]]]:
    yield from _serving(FakeEstimator())


def _ask(sock: zmq.Socket[bytes], parts: list[bytes]) -> dict[str, object]:
    sock.send_multipart(parts)
    head, _ = protocol.parse(sock.recv_multipart())
    return head


def _frame() -> Frame:
    return FakeCamera(FakeWorld(lift=0.295, show_pressure=True)).read()


def test_hello_and_a_frame(served: tuple[EstimatorServer, zmq.Socket[bytes]]) -> None:
    server, sock = served
    assert _ask(sock, protocol.hello(1)) == {"v": 1, "kind": "info", "id": 1,
                                             "estimator": "fake", "gripper": "tendon"}
    sock.send_multipart(protocol.encode_frame(_frame(), 2, "raw"))
    head, bufs = protocol.parse(sock.recv_multipart())
    assert head["kind"] == "pressure" and head["id"] == 2
    assert protocol.decode_pressure(head, bufs).force == pytest.approx(2.0, rel=0.1)
    assert server.served == 1


def test_bad_and_oversized_messages_are_refused_and_it_keeps_serving(
        served: tuple[EstimatorServer, zmq.Socket[bytes]]) -> None:
    server, sock = served
    bad = _ask(sock, [b"{not json"])
    assert bad["kind"] == "error" and "refused" in str(bad["message"])
    big = _ask(sock, [protocol.hello(5)[0], b"\0" * (2**20 - 100), b"\0" * 200])
    assert big["kind"] == "error" and "limit" in str(big["message"])
    odd = _ask(sock, [b'{"v": 1, "kind": "shell", "id": 6}'])
    assert "unknown message kind" in str(odd["message"])
    assert server.refused == 3
    assert _ask(sock, protocol.hello(7))["kind"] == "info"


def test_a_failing_estimator_is_an_error_reply() -> None:
    for _server, sock in _serving(_Broken()):
        head = _ask(sock, protocol.encode_frame(_frame(), 1, "raw"))
        assert head["kind"] == "error" and "out of GPU memory" in str(head["message"])
        assert _ask(sock, protocol.hello(2))["kind"] == "info"


def test_only_the_newest_queued_frame_is_estimated() -> None:
    est = FakeEstimator()
    server = EstimatorServer(est, "tcp://127.0.0.1:*", "fake")
    ctx: zmq.Context[zmq.Socket[bytes]] = zmq.Context()
    sock = ctx.socket(zmq.DEALER)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.RCVTIMEO, 10_000)
    sock.setsockopt(zmq.IDENTITY, b"robot")
    sock.connect(server.address)
    try:
        _ask_through(server, sock, protocol.hello(0))
        batch = [[b"robot", *protocol.encode_frame(_frame(), i, "raw")] for i in (1, 2, 3)]
        batch.insert(1, [b"robot", *protocol.hello(9)])
        server.answer(batch)
        kinds = {}
        for _ in range(4):
            head, _bufs = protocol.parse(sock.recv_multipart())
            kinds[head["id"]] = (head["kind"], head.get("message"))
        assert kinds == {1: ("error", "superseded by a newer frame"), 9: ("info", None),
                         2: ("error", "superseded by a newer frame"), 3: ("pressure", None)}
        assert est.calls == 1 and server.superseded == 2
    finally:
        sock.close()
        ctx.term()
        server.close()


def _ask_through(server: EstimatorServer, sock: zmq.Socket[bytes], parts: list[bytes]) -> None:
    """Send, let the server answer once, and read the reply (the connection is then up)."""
    sock.send_multipart(parts)
    stop = threading.Event()
    thread = threading.Thread(target=server.serve, args=(stop,), daemon=True)
    thread.start()
    sock.recv_multipart()
    stop.set()
    thread.join()
