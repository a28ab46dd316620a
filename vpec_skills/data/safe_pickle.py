"""Reading pickled NumPy arrays from files this project did not write, without running code.

VPEC's format stores each Sensel frame as a pickled NumPy array, and people share VPEC-format
data. ``pickle.load`` runs whatever a pickle names (``os.system`` through ``__reduce__``), so
:func:`load_array` unpickles with :class:`ArrayUnpickler`, which admits only the few callables
that rebuilding a NumPy array of numbers needs, and checks that what comes out is one.
"""

from __future__ import annotations

import codecs
import io
import os
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from vpec_skills.errors import InvalidInputError

MAX_PICKLE_BYTES = 64 * 1024 * 1024
"""Largest pickle :func:`load_array` reads (a Sensel frame is about 78 kB)."""

NUMERIC_KINDS = "biuf"
"""dtype kinds an array may have: bool, signed and unsigned integers, floats."""


def _latin1_encode(obj: Any, encoding: str = "utf-8", errors: str = "strict") -> bytes:
    """``_codecs.encode`` as protocol-2 pickles of bytes use it, limited to latin-1 of a str."""
    if not isinstance(obj, str) or codecs.lookup(encoding).name != "iso8859-1":
        raise pickle.UnpicklingError(
            f"_codecs.encode is only admitted for latin-1 text, got {type(obj).__name__} "
            f"in {encoding!r}"
        )
    return codecs.encode(obj, "latin-1", errors)


def _bytes(*args: Any) -> bytes:
    """``bytes`` as protocol-2 pickles of empty bytes use it; no sized allocation."""
    if len(args) > 1 or (args and not isinstance(args[0], (bytes, bytearray))):
        raise pickle.UnpicklingError("bytes() is only admitted without arguments or on bytes")
    return bytes(*args)


def _allowed() -> dict[tuple[str, str], Callable[..., Any] | type]:
    """The globals an array pickle may name, under every module path NumPy has used."""
    probe = np.zeros(1, np.float32)
    reconstruct: Callable[..., Any] = probe.__reduce__()[0]  # type: ignore[assignment]
    frombuffer: Callable[..., Any] = probe.__reduce_ex__(5)[0]  # type: ignore[assignment]
    out: dict[tuple[str, str], Callable[..., Any] | type] = {
        ("_codecs", "encode"): _latin1_encode,
        ("codecs", "encode"): _latin1_encode,
        ("builtins", "bytes"): _bytes,
        ("__builtin__", "bytes"): _bytes,
    }
    for mod in ("numpy", "numpy.core", "numpy._core"):
        out[(mod, "ndarray")] = np.ndarray
        out[(mod, "dtype")] = np.dtype
        out[(f"{mod}.multiarray", "_reconstruct")] = reconstruct
        out[(f"{mod}.numeric", "_frombuffer")] = frombuffer
    return out


class ArrayUnpickler(pickle.Unpickler):
    """An unpickler that refuses every global but those a NumPy array of numbers needs."""

    ALLOWED = _allowed()

    def find_class(self, module: str, name: str) -> Any:
        """Resolve an admitted global; refuse anything else (a pickle that would run code)."""
        obj = self.ALLOWED.get((module, name))
        if obj is None:
            raise pickle.UnpicklingError(
                f"refused global {module}.{name}: only NumPy arrays of numbers are admitted"
            )
        return obj

    def persistent_load(self, pid: Any) -> Any:
        """Refuse persistent ids (nothing in an array pickle uses them)."""
        raise pickle.UnpicklingError("refused a persistent id: only NumPy arrays are admitted")


def loads_array(data: bytes, source: str = "<bytes>") -> np.ndarray:
    """Unpickle ``data`` as a NumPy array of numbers, refusing anything else.

    Args:
        data: the pickle's bytes (protocols 2 to 5, as Python 3 writes NumPy arrays).
        source: what to name in the error (the file).

    Raises:
        InvalidInputError: naming ``source``, when the pickle names anything but what an
            array needs, is not an array of bool, integers or floats, or is corrupt.
    """
    try:
        obj = ArrayUnpickler(io.BytesIO(data)).load()
    except pickle.UnpicklingError as exc:
        raise InvalidInputError(f"unsafe or invalid pickle {source}: {exc}") from None
    except Exception as exc:
        raise InvalidInputError(
            f"cannot read pickle {source}: {type(exc).__name__}: {exc}"
        ) from None
    if not isinstance(obj, np.ndarray):
        raise InvalidInputError(
            f"pickle {source} holds a {type(obj).__name__}, not a NumPy array"
        )
    if obj.dtype.kind not in NUMERIC_KINDS or obj.dtype.fields is not None:
        raise InvalidInputError(
            f"pickle {source} holds an array of dtype {obj.dtype}, not of numbers"
        )
    return obj


def load_array(path: str | os.PathLike[str]) -> np.ndarray:
    """Read a pickled NumPy array of numbers from ``path`` without running any code in it.

    Raises:
        InvalidInputError: naming the file, when it cannot be read, is larger than
            :data:`MAX_PICKLE_BYTES`, or is not a plain array pickle (see :func:`loads_array`).
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_PICKLE_BYTES:
            raise InvalidInputError(
                f"pickle {p} is {size} bytes, more than the {MAX_PICKLE_BYTES} admitted"
            )
        data = p.read_bytes()
    except OSError as exc:
        raise InvalidInputError(f"cannot read pickle {p}: {exc}") from None
    return loads_array(data, str(p))
