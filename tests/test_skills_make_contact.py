"""Tests of MakeContact and ForceRegulator on the fake world (the sim tests live in
tests/test_skills_sim.py)."""

from __future__ import annotations

import pytest
from fake_world import make_context

from vpec_skills.skills import MakeContact, Reason, Status


@pytest.mark.parametrize("controller", ["bangbang", "pi"])
@pytest.mark.parametrize("target", [1.0, 3.0, 5.0])
def test_reaches_target_force(controller: str, target: float) -> None:
    w, _d, ctx = make_context()
    r = MakeContact(target_force=target, tolerance=0.3, force={"controller": controller}).run(ctx)
    assert r.status is Status.SUCCEEDED, r.message
    assert abs(w.force() - target) <= 0.3
    assert r.metrics["gt_force"] == pytest.approx(w.force())
    assert r.metrics["time_to_contact"] is not None


def test_estimates_stiffness() -> None:
    _w, _d, ctx = make_context(stiffness=800.0)
    r = MakeContact(target_force=4.0).run(ctx)
    assert r.succeeded
    assert r.metrics["stiffness"] == pytest.approx(800.0, rel=0.1)


def test_no_contact_after_max_descent() -> None:
    w, _d, ctx = make_context(tip_length=0.05)
    r = MakeContact(target_force=2.0, max_descent=0.05).run(ctx)
    assert r.reason is Reason.NO_CONTACT
    assert w.targets["lift"] == pytest.approx(w.lift)


def test_already_in_contact_regulates_down() -> None:
    w, _d, ctx = make_context(lift=0.285)
    assert w.force() == pytest.approx(6.0)
    r = MakeContact(target_force=2.0).run(ctx)
    assert r.succeeded and abs(w.force() - 2.0) <= 0.3
