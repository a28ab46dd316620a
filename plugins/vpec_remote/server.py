"""The estimator server behind ``vpec serve estimator``: any estimator, on a ZeroMQ ROUTER.

It answers each client's newest frame only: frames that queued up while it was busy are
answered with a ``superseded`` error, so a slow estimator never builds a backlog. A message it
cannot use is answered with an error and the server goes on serving.
"""

from __future__ import annotations

import threading

import zmq

from vpec_remote import protocol
from vpec_skills.interfaces import PressureEstimator
from vpec_skills.types import PressureImage


class EstimatorServer:
    """Serves ``estimator`` on ``bind`` (e.g. ``tcp://0.0.0.0:5555``; port ``*`` picks one).

    Args:
        estimator: what to serve (opened by the caller).
        bind: ZeroMQ endpoint to bind.
        name: the estimator's name, told to clients.
        max_bytes: largest message accepted; bigger ones are refused.
    """

    def __init__(self, estimator: PressureEstimator, bind: str, name: str = "estimator",
                 max_bytes: int = protocol.MAX_BYTES) -> None:
        self.estimator = estimator
        self.name = name
        self.max_bytes = int(max_bytes)
        self._ctx = zmq.Context()
        self._sock = self._ctx.socket(zmq.ROUTER)
        self._sock.setsockopt(zmq.LINGER, 0)
        self._sock.setsockopt(zmq.MAXMSGSIZE, self.max_bytes)
        self._sock.bind(bind)
        self.address: str = self._sock.getsockopt_string(zmq.LAST_ENDPOINT)
        self.served = 0
        self.refused = 0
        self.superseded = 0

    def serve(self, stop: threading.Event | None = None) -> None:
        """Answer requests until ``stop`` is set (or forever)."""
        while stop is None or not stop.is_set():
            if not self._sock.poll(100):
                continue
            batch: list[list[bytes]] = []
            while self._sock.poll(0):
                batch.append(self._sock.recv_multipart())
            self.answer(batch)

    def answer(self, batch: list[list[bytes]]) -> None:
        """Answer received messages (``[client identity, header, buffers...]`` each), each
        client's newest frame with its pressure and its older frames as superseded."""
        newest = {msg[0]: i for i, msg in enumerate(batch) if self._is_frame(msg)}
        for i, msg in enumerate(batch):
            self._answer(msg, superseded=newest.get(msg[0], i) != i)

    def _is_frame(self, msg: list[bytes]) -> bool:
        try:
            return bool(protocol.parse(msg[1:], self.max_bytes)[0]["kind"] == "frame")
        except protocol.ProtocolError:
            return False

    def _answer(self, msg: list[bytes], superseded: bool) -> None:
        identity, parts = msg[0], msg[1:]
        try:
            reply = self._reply(parts, superseded)
        except protocol.ProtocolError as exc:
            self.refused += 1
            reply = protocol.error(-1, f"refused: {exc}")
        self._sock.send_multipart([identity, *reply])

    def _reply(self, parts: list[bytes], superseded: bool) -> list[bytes]:
        head, buffers = protocol.parse(parts, self.max_bytes)
        msg_id = int(head["id"])
        if head["kind"] == "hello":
            return protocol.info(msg_id, self.name, self.estimator.gripper)
        if head["kind"] != "frame":
            raise protocol.ProtocolError(f"unknown message kind {head['kind']!r}")
        if superseded:
            self.superseded += 1
            return protocol.error(msg_id, "superseded by a newer frame")
        frame = protocol.decode_frame(head, buffers)
        try:
            pimg = self.estimator.estimate(frame)
        except Exception as exc:
            return protocol.error(msg_id, f"estimator failed: {type(exc).__name__}: {exc}")
        if not isinstance(pimg, PressureImage):
            return protocol.error(msg_id, f"estimator returned a {type(pimg).__name__}")
        self.served += 1
        return protocol.encode_pressure(pimg, msg_id)

    def close(self) -> None:
        """Unbind and release the socket. Idempotent."""
        if not self._sock.closed:
            self._sock.close(linger=0)
        self._ctx.term()
