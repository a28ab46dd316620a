"""Tests of the py_trees adapter: ticking without blocking, pre-emption cancels the skill."""

from __future__ import annotations

import py_trees
from vpec_fake import make_context

from vpec_skills.skills import MakeContact, Reason, Status
from vpec_skills.skills.trees import SkillBehaviour


def test_sequence_of_skills_ticks_to_success_and_writes_blackboard() -> None:
    w, _d, ctx = make_context()
    seq = py_trees.composites.Sequence(
        "press", memory=True,
        children=[
            SkillBehaviour("light", lambda: MakeContact(target_force=1.0), ctx),
            SkillBehaviour("firm", lambda: MakeContact(target_force=4.0), ctx, result_key="firm"),
        ],
    )
    tree = py_trees.trees.BehaviourTree(seq)
    for _ in range(1000):
        before = w.step_count
        tree.tick()
        assert w.step_count - before <= len(seq.children)
        if seq.status != py_trees.common.Status.RUNNING:
            break
    assert seq.status == py_trees.common.Status.SUCCESS
    assert abs(w.force() - 4.0) <= 0.3
    bb = py_trees.blackboard.Client(name="reader")
    bb.register_key("firm", access=py_trees.common.Access.READ)
    assert bb.firm.succeeded


def test_preemption_cancels_and_stops() -> None:
    w, _d, ctx = make_context()
    beh = SkillBehaviour("press", lambda: MakeContact(target_force=3.0), ctx)
    beh.tick_once()
    beh.tick_once()
    assert beh.status == py_trees.common.Status.RUNNING
    beh.stop(py_trees.common.Status.INVALID)
    assert beh.skill is not None and beh.skill.status is Status.CANCELLED
    assert beh.result is not None and beh.result.reason is Reason.CANCELLED
    assert w.stops == 1
    beh.stop(py_trees.common.Status.INVALID)
    assert w.stops == 1


def test_failure_maps_to_failure() -> None:
    _w, _d, ctx = make_context(tip_length=0.05)
    beh = SkillBehaviour("press", lambda: MakeContact(target_force=2.0, max_descent=0.02), ctx)
    for _ in range(200):
        beh.tick_once()
        if beh.status != py_trees.common.Status.RUNNING:
            break
    assert beh.status == py_trees.common.Status.FAILURE
    assert "NO_CONTACT" in beh.feedback_message
