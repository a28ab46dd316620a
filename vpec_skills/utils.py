"""Small helpers the library, the plugins and the ``vpec`` commands share.

They live here, not in :mod:`vpec_skills.cli`, so library code never imports the command line.
"""

from __future__ import annotations

import contextlib
import dataclasses
import signal
import sys
import threading
from collections.abc import Iterator
from typing import Any

HELD_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def jsonable(obj: Any) -> Any:
    """``json.dumps``' ``default=``: numpy arrays and scalars, dataclasses and sets as JSON
    values; anything else as its ``str``."""
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return dataclasses.asdict(obj)
    if isinstance(obj, (set, frozenset)):
        return sorted(obj)
    return str(obj)


def progress(iterable: Any = None, **kwargs: Any) -> Any:
    """A tqdm progress bar on stderr, hidden when stderr is not a terminal or under --json."""
    from tqdm import tqdm

    kwargs.setdefault("file", sys.stderr)
    kwargs.setdefault("dynamic_ncols", True)
    kwargs.setdefault("disable", None)
    return tqdm(iterable, **kwargs)


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM while the block runs, and deliver them when it ends.

    A Python signal handler that raises (Ctrl-C's ``KeyboardInterrupt``, and the ``vpec``
    commands' SIGTERM) while ctypes converts a call's arguments comes out as a
    ``ctypes.ArgumentError`` instead, which no ``except KeyboardInterrupt`` catches: the command
    then fails as an internal error, and a recording or a skill is not wound down. MuJoCo's
    EGL renderer makes such calls (PyOpenGL's ``eglMakeCurrent``) on every frame, so code that
    renders holds the signals around it. Off the main thread, or under a handler installed
    from C, the block runs unguarded.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in HELD_SIGNALS}
    if any(h is None for h in previous.values()):
        yield
        return
    held: list[int] = []
    for s in HELD_SIGNALS:
        signal.signal(s, lambda signum, frame: held.append(signum))
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        for signum in held:
            signal.raise_signal(signum)
