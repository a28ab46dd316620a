"""Tests for :mod:`vpec_skills.utils`."""

from __future__ import annotations

import ctypes
import ctypes.util
import signal
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from vpec_skills.utils import jsonable, signals_held


def _interrupting() -> None:
    raise KeyboardInterrupt


@pytest.fixture
def raising_sigint() -> Iterator[None]:
    """SIGINT raises KeyboardInterrupt, as the ``vpec`` commands' handler does."""
    previous = signal.signal(signal.SIGINT, lambda n, f: _interrupting())
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class _SignalledArg:
    """A ctypes argument whose conversion is where a signal arrives (as in PyOpenGL's)."""

    @classmethod
    def from_param(cls, obj: Any) -> ctypes.c_int:
        signal.raise_signal(signal.SIGINT)
        return ctypes.c_int(obj)


def _abs() -> Any:
    fn = ctypes.CDLL(ctypes.util.find_library("c")).abs
    fn.argtypes = [_SignalledArg]  # type: ignore[list-item]
    fn.restype = ctypes.c_int
    return fn


def test_a_signal_in_a_ctypes_conversion_is_no_keyboard_interrupt_unheld(
    raising_sigint: None,
) -> None:
    with pytest.raises(ctypes.ArgumentError, match="KeyboardInterrupt"):
        _abs()(-3)


def test_a_held_signal_interrupts_once_the_call_has_returned(raising_sigint: None) -> None:
    done = []
    with pytest.raises(KeyboardInterrupt), signals_held():
        done.append(_abs()(-3))
    assert done == [3]


def test_holding_puts_the_handlers_back_and_delivers_nothing_unsent(raising_sigint: None) -> None:
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with signals_held():
        pass
    assert {s: signal.getsignal(s) for s in before} == before


def test_jsonable_turns_numpy_and_sets_into_json_values() -> None:
    assert jsonable(np.arange(3)) == [0, 1, 2]
    assert jsonable(np.float32(0.5)) == 0.5
    assert jsonable({3, 1}) == [1, 3]
