"""The ``remote`` estimator: sends frames to ``vpec serve estimator`` and returns its answers.

One request is in flight at a time, and a reply that comes after its timeout is thrown away,
so the robot always works on its newest frame. A timeout, an absent server or a refusal raises
:class:`~vpec_skills.errors.EstimatorError`, which a skill counts as a dropped frame: its filter
predicts, and its ``stale_after`` stops the robot if no estimate comes back.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import zmq

from vpec_remote import protocol
from vpec_skills.errors import EstimatorError, InvalidInputError
from vpec_skills.interfaces import PressureEstimator
from vpec_skills.types import Frame, PressureImage


class RemoteEstimator(PressureEstimator):
    """An estimator served by another process or computer.

    Args:
        address: the server's ZeroMQ endpoint, e.g. ``tcp://gpu-box:5555``.
        timeout: longest wait for one estimate (s); a later reply is a dropped frame.
        encoding: how frames travel: "jpeg" (smaller, lossy) or "raw" (exact).
        quality: JPEG quality (1-100).
        connect_timeout: longest wait for the server's hello when opening (s).
        max_bytes: largest reply accepted.
    """

    def __init__(self, address: str, timeout: float = 0.5, encoding: str = "jpeg",
                 quality: int = 90, connect_timeout: float = 5.0,
                 max_bytes: int = protocol.MAX_BYTES) -> None:
        if encoding not in protocol.ENCODINGS:
            raise InvalidInputError(
                f"encoding must be one of {protocol.ENCODINGS}, got {encoding!r}")
        if not (timeout > 0 and connect_timeout > 0 and 1 <= quality <= 100):
            raise InvalidInputError("timeout and connect_timeout must be > 0, quality 1-100")
        self.address = address
        self.timeout = float(timeout)
        self.encoding = encoding
        self.quality = int(quality)
        self.connect_timeout = float(connect_timeout)
        self.max_bytes = int(max_bytes)
        self.served_by: str | None = None
        self._ctx: zmq.Context[Any] | None = None
        self._sock: zmq.Socket[Any] | None = None
        self._id = 0
        self.frame_bytes = 0
        """Size of the last frame request sent (header and image), bytes."""

    def open(self) -> None:
        """Connect and ask the server what it serves; a clear error when nobody answers."""
        if self._sock is not None:
            return
        self._ctx = zmq.Context()
        self._sock = self._ctx.socket(zmq.DEALER)
        self._sock.setsockopt(zmq.LINGER, 0)
        self._sock.setsockopt(zmq.IMMEDIATE, 1)
        self._sock.setsockopt(zmq.MAXMSGSIZE, self.max_bytes)
        self._sock.connect(self.address)
        try:
            head, _ = self._request(protocol.hello, self.connect_timeout, wait_for_peer=True)
        except EstimatorError as exc:
            self.close()
            raise EstimatorError(
                f"no estimator server answered at {self.address}: {exc} (start one with "
                f"`vpec serve estimator --bind {self.address}`)") from None
        self.served_by = str(head.get("estimator"))
        self.gripper = str(head.get("gripper", self.gripper))

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close(linger=0)
            self._sock = None
        if self._ctx is not None:
            self._ctx.term()
            self._ctx = None

    def estimate(self, frame: Frame) -> PressureImage:
        self.open()
        def build(msg_id: int) -> list[bytes]:
            parts = protocol.encode_frame(frame, msg_id, self.encoding, self.quality)
            self.frame_bytes = sum(len(p) for p in parts)
            return parts

        head, buffers = self._request(build, self.timeout)
        if head["kind"] != "pressure":
            raise EstimatorError(f"{self.address} answered a {head['kind']!r}, not pressure")
        return protocol.decode_pressure(head, buffers)

    def _request(self, build: Callable[[int], list[bytes]], timeout: float,
                 wait_for_peer: bool = False) -> tuple[dict[str, Any], list[bytes]]:
        sock = self._sock
        assert sock is not None
        self._id += 1
        msg_id = self._id
        deadline = time.monotonic() + timeout
        parts = build(msg_id)
        if wait_for_peer:
            sock.poll(max(1, int(timeout * 1000)), zmq.POLLOUT)
        try:
            sock.send_multipart(parts, flags=zmq.NOBLOCK)
        except zmq.Again:
            raise EstimatorError(f"no estimator server connected at {self.address}") from None
        while True:
            left = deadline - time.monotonic()
            if left <= 0 or not sock.poll(max(1, int(left * 1000))):
                raise EstimatorError(f"no reply from {self.address} within {timeout:g} s")
            head, buffers = protocol.parse(sock.recv_multipart(), self.max_bytes)
            if head["id"] == msg_id:
                break
            if head["id"] < 0:
                raise EstimatorError(f"{self.address}: {head.get('message')}")
        if head["kind"] == "error":
            raise EstimatorError(f"{self.address}: {head.get('message')}")
        return head, buffers
