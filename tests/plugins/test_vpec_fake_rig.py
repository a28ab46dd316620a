"""make_context builds a whole rig on which the skills run."""

from __future__ import annotations

import pytest
from vpec_fake.rig import make_context
from vpec_fake.world import FakeWorld

from vpec_skills.skills import MakeContact


def test_make_contact_succeeds_on_the_rig() -> None:
    w, d, ctx = make_context(object_xy=None)
    r = MakeContact(target_force=2.0).run(ctx)
    assert r.succeeded, r.message
    assert w.force() == pytest.approx(2.0, abs=0.5)
    assert d.world is w and ctx.detector is not None


def test_given_world_and_no_detector() -> None:
    w = FakeWorld(tip_length=0.0)
    w2, _d, ctx = make_context(w, detector=False)
    assert w2 is w and ctx.detector is None
    assert not MakeContact(target_force=2.0).run(ctx).succeeded
