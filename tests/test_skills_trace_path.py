"""Tests of TracePath and ProbeJacobian on the fake world with stick-slip and base slip."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from vpec_fake import FakeWorld, make_context

from vpec_skills.errors import InvalidInputError
from vpec_skills.skills import ProbeJacobian, Reason, SkillResult, Status, TracePath, square
from vpec_skills.skills.points import point_along, polyline_distance

KIN = ((1000.0, 0.0), (0.0, 1000.0))


def _trace(open_loop: bool, **kw: object) -> tuple[FakeWorld, SkillResult]:
    w, _d, ctx = make_context(friction=1.0, base_scale=0.75, object_xy=None)
    params: dict[str, Any] = dict(waypoints=square(0.04), units="m", force=2.0, open_loop=open_loop,
                  point="fingertips", jacobian=KIN)
    params.update(kw)
    r = TracePath(**params).run(ctx)
    return w, r


def _num(r: SkillResult, key: str) -> float:
    """The numeric metric ``key`` of ``r`` (a metric may also be a string, a flag or None)."""
    v = r.metrics[key]
    assert isinstance(v, int | float), (key, v)
    return v


def test_closed_loop_beats_open_loop_by_three() -> None:
    _w, ro = _trace(True)
    _w, rc = _trace(False)
    assert ro.succeeded and rc.succeeded
    assert _num(rc, "gt_rms_error_m") < _num(ro, "gt_rms_error_m") / 3
    assert _num(rc, "rms_error_px") < 3.0
    assert _num(rc, "jacobian_updates") > 0


def test_probed_jacobian_is_used_when_none_given() -> None:
    _w, r = _trace(False, jacobian=None)
    assert r.succeeded, r.message
    assert [c.skill for c in r.children] == ["make_contact", "probe_jacobian"]
    assert _num(r, "rms_error_px") < 6.0


def test_probe_on_a_frictionless_table_finds_the_true_jacobian() -> None:
    _w, _d, ctx = make_context(object_xy=None)
    from vpec_skills.skills import MakeContact

    assert MakeContact(target_force=2.0).run(ctx).succeeded
    probe = ProbeJacobian(point="fingertips", force=2.0)
    r = probe.run(ctx)
    assert r.succeeded and probe.jacobian is not None
    assert np.allclose(probe.jacobian.J, np.array(KIN), atol=30.0)


def test_contact_lost_when_the_table_disappears() -> None:
    w, _d, ctx = make_context(object_xy=None)
    sk = TracePath(waypoints=square(0.04), force=2.0, jacobian=KIN)
    sk.start(ctx)
    while sk.tick() is Status.RUNNING and sk.phase != "trace":
        pass
    w.tip_length = 0.0
    while sk.tick() is Status.RUNNING:
        pass
    assert sk.result is not None and sk.result.reason is Reason.CONTACT_LOST


def test_bad_waypoints() -> None:
    with pytest.raises(InvalidInputError, match="waypoints"):
        TracePath(waypoints=[(0.0, 0.0)])
    with pytest.raises(InvalidInputError, match="units"):
        TracePath(waypoints=square(), units="cm")


def test_path_helpers() -> None:
    path = np.array(square(10.0))
    assert np.allclose(point_along(path, 15.0), [10.0, 5.0])
    assert np.allclose(point_along(path, 100.0), [0.0, 0.0])
    d = polyline_distance([[5.0, 1.0], [12.0, 5.0]], path)
    assert np.allclose(d, [1.0, 2.0])


def test_open_loop_by_segments_sends_one_move_per_waypoint() -> None:
    _w, d, ctx = make_context(object_xy=None)
    r = TracePath(waypoints=square(0.03), force=2.0, jacobian=KIN, open_loop=True,
                  open_loop_mode="segments", point="fingertips").run(ctx)
    assert r.succeeded, r.message
    moves = [c for c in d.commands if c[0] == "move_to" and c[1] in ("base", "arm")]
    assert len(moves) == 8  # 4 segments x 2 joints
    assert _num(r, "rms_error_px") < 1.0


@pytest.mark.slow
def test_sim_square_closed_loop_rms_below_a_third_of_open_loop() -> None:
    """The paper's Fig. 6 criterion on the sim, traced as ``vpec reproduce --quick`` traces it
    (the oracle estimate, a 3 cm square at 2 cm/s, 12 Hz, the probed Jacobian, the open loop
    streaming its joint path): the open loop drifts (32 mm RMS in the run recorded in
    docs/notebook/test-gates-2026-12-23.md) and IBVS must stay under a third of it (5.5 mm
    there). The true path is the ground-truth centre of pressure."""
    pytest.importorskip("mujoco")
    from vpec_skills.experiments import trajectory
    from vpec_skills.experiments.common import ReproduceConfig

    cfg = ReproduceConfig.preset(True, estimator="oracle")
    runs = {t.mode: trajectory.run_trial(t) for t in trajectory.trials(cfg, "oracle")}
    assert set(runs) == {"open_loop", "ibvs"}
    for mode, rec in runs.items():
        assert rec["status"] == "SUCCEEDED", (mode, rec["reason"], rec["message"])
    assert runs["ibvs"]["completed"] >= 0.99, runs["ibvs"]["completed"]
    open_rms, closed_rms = runs["open_loop"]["rms_m"], runs["ibvs"]["rms_m"]
    assert closed_rms < open_rms / 3, (closed_rms, open_rms)


def test_kinematic_jacobian_from_the_homography_at_the_contact() -> None:
    _w, _d, ctx = make_context(object_xy=None)
    sk = TracePath(waypoints=square(0.02), force=2.0, jacobian="kinematic", point="fingertips")
    r = sk.run(ctx)
    assert r.succeeded and [c.skill for c in r.children] == ["make_contact"]
    assert sk.jacobian is not None and np.allclose(sk.jacobian.J0, np.array(KIN), atol=1e-3)
    with pytest.raises(InvalidInputError, match="kinematic"):
        TracePath(waypoints=square(), jacobian="rigid")
