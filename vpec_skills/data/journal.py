"""Append-only JSON-lines journals: what a recording has written survives a kill or power cut.

A :class:`Journal` appends one record per line, handed to the OS whole by one ``write`` (no
buffer of ours in between), so a killed process loses nothing it had appended; every
``sync_every`` seconds it also makes the journal and the files registered with it durable
(``fsync``), so a power cut loses at most that much. :func:`read_journal` reads the records back
and drops a torn last line (the record being written when the process died), or anything after
a line that does not parse.

A record is in once its line is whole in the file, whatever happens after: an exception (a
signal's ``KeyboardInterrupt``) that leaves :meth:`Journal.append` part-way is settled with
:meth:`Journal.settle`, which reads the file to say whether the line went in.
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from types import TracebackType
from typing import Any, Self

SYNC_EVERY_S = 1.0
"""Default wall-clock period of the journal's fsync (s): what a power cut may lose."""


def fsync_path(path: str | os.PathLike[str]) -> None:
    """``fsync`` a file or folder by path (folders make new names durable); errors ignored."""
    flags = os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) if Path(path).is_dir() else os.O_RDONLY
    try:
        fd = os.open(path, flags)
    except OSError:
        return
    try:
        with contextlib.suppress(OSError):
            os.fsync(fd)
    finally:
        os.close(fd)


def write_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` under a temporary name, then rename: all of it or nothing."""
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
    os.replace(tmp, p)


def write_json_atomic(path: str | os.PathLike[str], doc: Any, default: Callable[[Any], Any] |
                      None = None, indent: int | None = 2) -> None:
    """Write a JSON document durably and atomically (temporary file, fsync, rename, fsync dir)."""
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=indent, default=default)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, p)
    fsync_path(p.parent)


class Journal:
    """An append-only JSON-lines file, one ``write`` per record, fsynced every ``sync_every`` s.

    Args:
        path: the journal file (created, or appended to).
        sync_every: wall-clock seconds between fsyncs; 0 syncs every record.
        default: JSON encoder fallback for values json cannot write (numpy scalars...).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        sync_every: float = SYNC_EVERY_S,
        default: Callable[[Any], Any] | None = None,
    ) -> None:
        self.path = Path(path)
        self.sync_every = float(sync_every)
        self.default = default
        self._fd: int | None = os.open(self.path, os.O_RDWR | os.O_APPEND | os.O_CREAT, 0o644)
        self._pending: list[Path] = []
        self._dirs: set[Path] = {self.path.parent}
        self._last_sync = time.monotonic()

    @property
    def size(self) -> int:
        """Bytes in the journal file now: the mark to :meth:`settle` an append against."""
        if self._fd is None:
            raise ValueError(f"journal {self.path} is closed")
        return os.fstat(self._fd).st_size

    def append(self, record: Any, files: Iterable[str | os.PathLike[str]] = ()) -> None:
        """Append one record as a whole line; ``files`` (written before it) are synced with it.

        The record is in the journal once its line is written, before the periodic fsync; an
        exception that leaves here part-way is settled with :meth:`settle`.
        """
        if self._fd is None:
            raise ValueError(f"journal {self.path} is closed")
        data = (json.dumps(record, default=self.default, separators=(",", ":")) + "\n").encode()
        for f in files:
            p = Path(f)
            self._pending.append(p)
            self._dirs.add(p.parent)
        view = memoryview(data)
        while view:
            view = view[os.write(self._fd, view) :]
        if time.monotonic() - self._last_sync >= self.sync_every:
            self.sync()

    def settle(self, mark: int) -> bool:
        """Whether an :meth:`append` begun at ``mark`` (:attr:`size` then) put its line in whole.

        Called after an exception left the append part-way: a whole line stays (the record is
        in); part of one is cut off, so the journal ends on a whole line again.
        """
        if self._fd is None:
            raise ValueError(f"journal {self.path} is closed")
        size = os.fstat(self._fd).st_size
        if size <= mark:
            return False
        if os.pread(self._fd, 1, size - 1) == b"\n":
            return True
        os.ftruncate(self._fd, mark)
        return False

    def sync(self) -> None:
        """Make the registered files, their folders and the journal durable now."""
        if self._fd is None:
            return
        for p in self._pending:
            fsync_path(p)
        for d in self._dirs:
            fsync_path(d)
        self._pending.clear()
        with contextlib.suppress(OSError):
            os.fsync(self._fd)
        self._last_sync = time.monotonic()

    def close(self) -> None:
        """Sync and close. Idempotent."""
        if self._fd is None:
            return
        self.sync()
        fd, self._fd = self._fd, None
        os.close(fd)

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def read_journal(path: str | os.PathLike[str]) -> tuple[list[Any], int]:
    """The records of a journal, and how many lines at its end were dropped.

    A last line without its newline is the record being written when the writer died; it is
    dropped, as is everything from the first line that does not parse (garbage a power cut
    left), so what comes back is a prefix of what was appended.
    """
    try:
        text = Path(path).read_bytes().decode("utf-8", errors="replace")
    except FileNotFoundError:
        return [], 0
    lines = text.split("\n")
    tail = lines.pop()
    dropped = 1 if tail.strip() else 0
    records: list[Any] = []
    for i, line in enumerate(lines):
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            return records, dropped + len(lines) - i
    return records, dropped
