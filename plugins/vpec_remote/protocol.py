"""The wire format between the ``remote`` estimator and ``vpec serve estimator``.

Every message is a ZeroMQ multipart message: one UTF-8 JSON header, then raw buffers. Nothing
is pickled or evaluated, so a reachable port runs no code sent to it; a message that does not
parse, is of another version, or is larger than the receiver's ``max_bytes`` is refused with
:class:`ProtocolError`.

Header fields (all messages): ``v`` (:data:`VERSION`), ``kind`` and ``id`` (the request's
number, echoed in its reply). Kinds:

- ``hello`` (no buffers), answered by ``info``: ``estimator``, ``gripper``.
- ``frame``: ``timestamp``, ``camera``, ``homography`` (3x3 list or null), ``encoding``
  ("raw": H*W*3 uint8 bytes; "jpeg": a JPEG file), ``shape`` ([H, W, 3]). Answered by
- ``pressure``: ``timestamp``, ``camera``, ``homography``, ``shape`` ([H, W]), ``force_std``;
  two buffers, the pressure (Pa) and the pixel areas (m^2), little-endian float32.
- ``error``: ``message``; the server keeps serving.
"""

from __future__ import annotations

import json
from typing import Any

import cv2
import numpy as np

from vpec_skills.errors import InvalidInputError
from vpec_skills.types import Frame, PressureImage

VERSION = 1
ENCODINGS = ("raw", "jpeg")
MAX_BYTES = 64 * 2**20
"""Default cap on one message (64 MiB): a 4K RGB frame raw is 25 MB."""
MAX_SIDE = 8192
F32 = np.dtype("<f4")


class ProtocolError(InvalidInputError):
    """A message that is not what the protocol allows; the message says what is wrong."""


def _header(kind: str, msg_id: int, **fields: Any) -> bytes:
    return json.dumps({"v": VERSION, "kind": kind, "id": msg_id, **fields}).encode()


def hello(msg_id: int) -> list[bytes]:
    """A request for the server's :func:`info`."""
    return [_header("hello", msg_id)]


def info(msg_id: int, estimator: str, gripper: str) -> list[bytes]:
    """The server's answer to ``hello``: what it serves."""
    return [_header("info", msg_id, estimator=estimator, gripper=gripper)]


def error(msg_id: int, message: str) -> list[bytes]:
    """A refusal; ``message`` says why."""
    return [_header("error", msg_id, message=message)]


def _homography(h: Any) -> list[list[float]] | None:
    return None if h is None else np.asarray(h, dtype=np.float64).tolist()


def encode_frame(frame: Frame, msg_id: int, encoding: str = "raw",
                 quality: int = 90) -> list[bytes]:
    """A ``frame`` request: the image raw or as a JPEG of ``quality`` (1-100)."""
    if encoding not in ENCODINGS:
        raise InvalidInputError(f"encoding must be one of {ENCODINGS}, got {encoding!r}")
    img = np.ascontiguousarray(frame.image)
    if encoding == "jpeg":
        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR),
                               [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
        if not ok:
            raise InvalidInputError("JPEG encoding of the frame failed")
        payload = buf.tobytes()
    else:
        payload = img.tobytes()
    head = _header("frame", msg_id, timestamp=frame.timestamp, camera=frame.camera,
                   homography=_homography(frame.homography), encoding=encoding,
                   shape=list(img.shape))
    return [head, payload]


def encode_pressure(p: PressureImage, msg_id: int) -> list[bytes]:
    """A ``pressure`` reply."""
    head = _header("pressure", msg_id, timestamp=p.timestamp, camera=p.camera,
                   homography=_homography(p.homography), shape=list(p.pressure.shape),
                   force_std=p.force_std)
    return [head, p.pressure.astype(F32).tobytes(), p.pixel_area.astype(F32).tobytes()]


def parse(parts: list[bytes], max_bytes: int = MAX_BYTES) -> tuple[dict[str, Any], list[bytes]]:
    """The header and buffers of a received message, after the size and version checks."""
    size = sum(len(p) for p in parts)
    if size > max_bytes:
        raise ProtocolError(f"message of {size} bytes is over the {max_bytes}-byte limit")
    if not parts:
        raise ProtocolError("empty message")
    try:
        head = json.loads(parts[0].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ProtocolError(f"header is not UTF-8 JSON: {exc}") from None
    if not isinstance(head, dict):
        raise ProtocolError("header must be a JSON object")
    if head.get("v") != VERSION:
        raise ProtocolError(f"protocol version {head.get('v')!r}; this side speaks {VERSION}")
    if not isinstance(head.get("kind"), str) or not isinstance(head.get("id"), int):
        raise ProtocolError("header needs a string 'kind' and an integer 'id'")
    return head, parts[1:]


def _shape(head: dict[str, Any], ndim: int) -> tuple[int, ...]:
    shape = head.get("shape")
    ok = (isinstance(shape, list) and len(shape) == ndim
          and all(isinstance(n, int) and 0 < n <= MAX_SIDE for n in shape))
    if not ok:
        raise ProtocolError(f"shape must be {ndim} positive integers <= {MAX_SIDE}, got {shape!r}")
    return tuple(int(n) for n in shape)  # type: ignore[union-attr]


def _float(head: dict[str, Any], key: str) -> float:
    value = head.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ProtocolError(f"{key} must be a number, got {value!r}")
    return float(value)


def decode_frame(head: dict[str, Any], buffers: list[bytes]) -> Frame:
    """The :class:`Frame` of a ``frame`` request."""
    shape = _shape(head, 3)
    if shape[2] != 3 or len(buffers) != 1:
        raise ProtocolError("a frame is one RGB buffer of shape [H, W, 3]")
    enc = head.get("encoding")
    if enc == "raw":
        if len(buffers[0]) != shape[0] * shape[1] * 3:
            raise ProtocolError(f"raw frame of {len(buffers[0])} bytes does not match {shape}")
        img: np.ndarray = np.frombuffer(buffers[0], np.uint8).reshape(shape)
    elif enc == "jpeg":
        bgr = cv2.imdecode(np.frombuffer(buffers[0], np.uint8), cv2.IMREAD_COLOR)
        if bgr is None or bgr.shape != shape:
            raise ProtocolError(f"JPEG does not decode to an image of shape {shape}")
        img = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    else:
        raise ProtocolError(f"encoding must be one of {ENCODINGS}, got {enc!r}")
    try:
        return Frame(img, _float(head, "timestamp"), str(head.get("camera", "camera")),
                     homography=head.get("homography"))
    except InvalidInputError as exc:
        raise ProtocolError(f"bad frame: {exc}") from None


def decode_pressure(head: dict[str, Any], buffers: list[bytes]) -> PressureImage:
    """The :class:`PressureImage` of a ``pressure`` reply."""
    shape = _shape(head, 2)
    n = shape[0] * shape[1] * F32.itemsize
    if len(buffers) != 2 or any(len(b) != n for b in buffers):
        raise ProtocolError(f"a pressure reply is two float32 buffers of shape {shape}")
    std = head.get("force_std")
    try:
        return PressureImage(
            np.frombuffer(buffers[0], F32).reshape(shape).astype(np.float64),
            head.get("homography"),  # type: ignore[arg-type]
            np.frombuffer(buffers[1], F32).reshape(shape).astype(np.float64),
            _float(head, "timestamp"), str(head.get("camera", "camera")),
            None if std is None else _float(head, "force_std"),
        )
    except InvalidInputError as exc:
        raise ProtocolError(f"bad pressure image: {exc}") from None
