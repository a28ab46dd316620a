"""The ``replay`` sensor: the pressure frames of a recorded VPEC sequence, in order."""

from __future__ import annotations

import os
from pathlib import Path

from vpec_skills.data.sequence import SequenceReader
from vpec_skills.errors import InvalidInputError, SensorError
from vpec_skills.interfaces import PressureSensor
from vpec_skills.types import SensorFrame


class ReplaySensor(PressureSensor):
    """Replays ``force/*.pkl`` of a VPEC sequence folder as SensorFrames (Pa) with its timesteps.

    The pickles are read without running code (a downloaded one that would is refused with a
    ``SensorError`` naming the file); an unfinished recording replays up to its last complete
    frame.

    Args:
        path: the sequence folder (with metadata.json).
        loop: start over at the end (timestamps keep increasing) instead of raising.
        start: the first frame to replay.
    """

    def __init__(self, path: str | os.PathLike[str], loop: bool = False, start: int = 0) -> None:
        self.path = Path(path)
        self.loop = loop
        self.start = int(start)
        self._seq: SequenceReader | None = None
        self._next = self.start
        self._lap = 0

    def open(self) -> None:
        if self._seq is not None:
            return
        try:
            seq = SequenceReader(self.path)
        except InvalidInputError as exc:
            raise SensorError(f"replay sensor: {exc}") from exc
        if seq.num_frames == 0:
            raise SensorError(f"replay sensor: sequence {self.path} has no frames")
        if not 0 <= self.start < seq.num_frames:
            raise SensorError(
                f"replay sensor: start frame {self.start} is outside 0..{seq.num_frames - 1}"
            )
        self._seq = seq
        self._next, self._lap = self.start, 0

    def close(self) -> None:
        self._seq = None

    @property
    def num_frames(self) -> int:
        """Frames in the sequence."""
        self.open()
        assert self._seq is not None
        return self._seq.num_frames

    def read(self) -> SensorFrame:
        self.open()
        seq = self._seq
        assert seq is not None
        if self._next >= seq.num_frames:
            if not self.loop:
                raise SensorError(
                    f"replay sensor: sequence {self.path} ended after {seq.num_frames} frames"
                )
            self._next, self._lap = self.start, self._lap + 1
        t = self._next
        self._next += 1
        try:
            frame = seq.sensor_frame(t)
        except InvalidInputError as exc:
            raise SensorError(f"replay sensor: {exc}") from exc
        if self._lap == 0:
            return frame
        ts = seq.timesteps
        step = ts[1] - ts[0] if len(ts) > 1 else 1.0
        span = ts[-1] - ts[self.start] + step
        return SensorFrame(frame.pressure, frame.pitch, frame.timestamp + self._lap * span)
