"""The sim's real-time pacing."""

from __future__ import annotations

import pytest
from vpec_sim import pacing


def test_the_pacer_sleeps_only_while_simulated_time_is_ahead(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    clock = {"now": 100.0}
    slept: list[float] = []
    monkeypatch.setattr("vpec_sim.pacing.time.monotonic", lambda: clock["now"])
    monkeypatch.setattr("vpec_sim.pacing.time.sleep", slept.append)
    p = pacing.Pacer()
    p.wait(0.0)
    assert slept == [] and p.wall0 == 100.0
    p.wait(0.5)
    assert slept == [pytest.approx(0.5)]
    clock["now"] = 101.0
    p.wait(0.7)
    assert len(slept) == 1
    p.reset()
    assert p.wall0 is None
