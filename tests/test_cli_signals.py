"""Ctrl-C and SIGTERM for the commands: the first winds down, the second stops and exits now."""

from __future__ import annotations

import os
import signal

import pytest

from vpec_skills.cli import signals
from vpec_skills.cli.signals import Interrupts


class _Exited(Exception):
    pass


def test_first_signal_raises_keyboard_interrupt_and_names_its_code() -> None:
    it = Interrupts()
    with pytest.raises(KeyboardInterrupt):
        it.handle(signal.SIGTERM, None)
    assert (it.exit_code, it.name) == (143, "SIGTERM")
    assert (Interrupts().exit_code, Interrupts().name) == (130, "SIGINT")


def test_a_second_signal_stops_the_robot_then_exits_at_once() -> None:
    it = Interrupts()
    events: list[str] = []
    it.add_stop(lambda: events.append("stop"))

    def exit_(code: int) -> None:
        events.append(f"exit {code}")
        raise _Exited

    it.exit = exit_  # type: ignore[assignment]
    with pytest.raises(KeyboardInterrupt):
        it.handle(signal.SIGINT, None)
    assert events == []
    with pytest.raises(_Exited):
        it.handle(signal.SIGINT, None)
    assert events == ["stop", "exit 130"]


def test_a_stop_that_hangs_or_raises_does_not_keep_it_from_exiting() -> None:
    it = Interrupts()
    calls: list[str] = []

    def broken() -> None:
        calls.append("broken")
        raise RuntimeError("bus")

    it.add_stop(broken)
    it.add_stop(lambda: calls.append("second"))
    it.remove_stop(print)
    codes: list[int] = []
    it.exit = codes.append  # type: ignore[assignment]
    it.signum = signal.SIGTERM
    it.stop_and_exit()
    assert calls == ["broken", "second"] and codes == [143]


def test_install_routes_real_signals_and_restore_puts_back_the_old_handlers() -> None:
    before = signal.getsignal(signal.SIGTERM)
    it = Interrupts().install()
    try:
        assert signals.current() is it
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):
                pass
        assert it.signum == signal.SIGTERM
    finally:
        it.restore()
    assert signal.getsignal(signal.SIGTERM) is before
    assert signals.current() is not it
