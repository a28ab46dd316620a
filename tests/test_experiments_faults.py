"""A CI-sized fault campaign on the sim: every fault kind against MakeContact, a few against
TracePath and GraspSmallObject (probing their Jacobian when the fault hits), one seed."""

from __future__ import annotations

import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest

from vpec_skills.experiments.faults import (
    FAULTS,
    FORCE_MARGIN,
    CampaignConfig,
    RunRecord,
    format_summary,
    run_campaign,
    summary,
)
from vpec_skills.registry import available

needs_sim = pytest.mark.skipif(
    "sim" not in available("vpec_skills.drivers"), reason="needs the sim driver plugin"
)

OTHERS = ("freeze", "driver_hang", "interrupt")


@pytest.fixture(scope="module")
def records() -> list[RunRecord]:
    cfg = CampaignConfig(seeds=(0,), quick=True, settle_frames=3)
    runs = [(f, "make_contact", 0) for f in FAULTS]
    runs += [(f, s, 0) for s in ("trace_path", "grasp") for f in OTHERS]
    return run_campaign(cfg, runs=iter(runs), probe=False)


@pytest.mark.slow
@needs_sim
def test_every_fault_kind_ran_and_every_invariant_held(records: list[RunRecord]) -> None:
    assert {r.fault for r in records} == set(FAULTS)
    bad = {f"{r.fault}/{r.skill}": r.checks for r in records if not r.ok}
    assert not bad, bad
    s = summary(records)
    assert s["invariant_failures"] == 0 and s["runs"] == len(FAULTS) + 2 * len(OTHERS)
    assert s["max_gt_force_over_ceiling_n"] <= FORCE_MARGIN
    assert "invariant" in format_summary(s)


@pytest.mark.slow
@needs_sim
def test_faults_a_monitor_can_see_are_stopped_within_one_period(
    records: list[RunRecord],
) -> None:
    seen = {"drop", "freeze", "delay", "driver_raise", "driver_hang", "effort_trip", "cancel"}
    seen |= {"interrupt"}
    for r in records:
        if r.fault in seen:
            assert r.detectable_at is not None, (r.fault, r.skill, r.message)
            assert r.time_to_stop is not None and r.time_to_stop <= 1 / 30 + 1e-6


@pytest.mark.slow
@needs_sim
def test_outcomes_name_the_fault(records: list[RunRecord]) -> None:
    mc = {r.fault: r for r in records if r.skill == "make_contact"}
    assert mc["none"].status == "SUCCEEDED"
    assert mc["drop"].reason == "CAMERA_ERROR"
    assert mc["freeze"].reason == "STALE_ESTIMATE" and "same image" in mc["freeze"].message
    assert mc["delay"].reason == "STALE_ESTIMATE"
    assert mc["driver_raise"].reason == "DRIVER_ERROR"
    assert mc["driver_hang"].reason == "DRIVER_ERROR" and "did not return" in mc[
        "driver_hang"
    ].message
    assert mc["effort_trip"].reason == "EFFORT_LIMIT"
    assert mc["cancel"].status == "CANCELLED" and mc["interrupt"].status == "CANCELLED"
    assert mc["interrupt"].interrupt_propagated is True
    # a blank camera no longer blinds the force loop: the fused sense presses on the lift's
    # travel and effort (the camera is needed for *where*, not for how hard)
    assert mc["empty"].status == "SUCCEEDED"
    assert all(r.closed for r in records)


def test_the_grasp_finds_its_penny_with_the_color_detector_and_a_failing_one_is_an_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import sys

    from vpec_skills.errors import PluginLoadError
    from vpec_skills.experiments.faults import _build, sim_rig

    assert sim_rig().detector == "color"
    monkeypatch.setitem(sys.modules, "vpec_color.detector", None)
    with pytest.raises(PluginLoadError, match="'color'"):
        _build(sim_rig(), "grasp", 0, [])


def test_a_summary_of_a_campaign_on_ground_truth_detection_says_so() -> None:
    rec = RunRecord("none", "grasp", 0, "SUCCEEDED", "OK", checks={"stop": True})
    assert "ground-truth detection" in format_summary(summary([rec], detector="truth"))
    assert "ground-truth" not in format_summary(summary([rec], detector="color"))


def test_cli_prints_the_table_and_exits_1_when_an_invariant_fails(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import vpec_skills.experiments.faults as campaign
    from vpec_skills.cli.main import main

    good = RunRecord("none", "make_contact", 0, "SUCCEEDED", "OK", checks={"stop": True})
    good.peak_gt_force = 3.1
    bad = RunRecord("freeze", "make_contact", 0, "SUCCEEDED", "OK", checks={"stop": False})
    bad.time_to_stop = 0.1
    monkeypatch.setattr(campaign, "run_campaign", lambda cfg, rig, on_run: [good, bad])
    code = main(["faults", "--seeds", "1", "--skills", "make_contact", "--faults", "none,freeze"])
    out, err = capsys.readouterr()
    assert code == 1 and "freeze/make_contact/seed0" in err
    assert "FAIL stop" in out and "3.10" in out and "100" in out
    assert "2 runs, 1 with a failed invariant" in out
    monkeypatch.setattr(campaign, "run_campaign", lambda cfg, rig, on_run: [good])
    assert main(["faults", "--json", "--seeds", "1"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["summary"]["invariant_failures"] == 0 and doc["runs"][0]["ok"] is True


@needs_sim
def test_an_interrupt_that_never_came_is_not_held_against_the_skill() -> None:
    from vpec_skills.experiments.faults import run_one, sim_rig

    rig = sim_rig()
    rig.skill_options["make_contact"] = {"scene": "tendon_table", "robot": {"height": -0.006}}
    rec = run_one("interrupt", "make_contact", 0, rig=rig,
                  cfg=CampaignConfig(seeds=(0,), quick=True, settle_frames=3))
    assert rec.reason == "FORCE_LIMIT" and rec.duration is not None
    assert rec.duration < rec.fault_start and rec.interrupt_propagated is False
    assert rec.checks["typed"]
