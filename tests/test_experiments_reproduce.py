"""``vpec reproduce``: the report's structure, numbers from ground truth, and the CLI.

The end-to-end test runs ``vpec reproduce --quick`` in-process on a smaller budget (one trial per
experiment, every experiment at 12 Hz, the robot experiments on the oracle, the estimation
experiment on the bundled model when present) and checks that the report holds real, finite
numbers measured from the world's ground truth.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import pytest

from vpec_skills.errors import InvalidInputError
from vpec_skills.experiments import force, grasping, reproduce, trajectory
from vpec_skills.experiments.common import (
    TABLE_II,
    ReproduceConfig,
    estimator_available,
    run_trials,
    stats,
    trial_seed,
)

os.environ.setdefault("MUJOCO_GL", "egl")


def test_config_presets_and_validation() -> None:
    full = ReproduceConfig.preset(False)
    assert full.force_targets == (0.0, 1.0, 2.0, 3.0, 4.0, 5.0) and full.force_trials == 10
    assert len(full.grasp_objects) == 11 and full.grasp_trials == 10
    assert full.traj_side == pytest.approx(0.08)
    quick = ReproduceConfig.preset(True, seed=3)
    assert quick.quick and quick.seed == 3 and quick.force_trials < full.force_trials
    assert ReproduceConfig.preset(True, estimator="oracle").estimators() == ["oracle"]
    assert ReproduceConfig.preset(False).estimators() == ["vpecnet", "oracle"]
    with pytest.raises(InvalidInputError, match="estimator"):
        ReproduceConfig(estimator="magic")
    with pytest.raises(InvalidInputError, match="experiment"):
        ReproduceConfig(experiments=("dance",))
    with pytest.raises(InvalidInputError, match="Table II"):
        ReproduceConfig(grasp_objects=("banana",))


def test_trial_seeds_are_distinct_and_reproducible() -> None:
    seeds = {trial_seed(0, 5, t, k) for t in range(6) for k in range(10)}
    assert len(seeds) == 60
    assert trial_seed(1, 5, 0, 0) == trial_seed(1, 5, 0, 0) != trial_seed(2, 5, 0, 0)
    cfg = ReproduceConfig.preset(False)
    assert len(force.trials(cfg, "oracle")) == 60
    assert len(grasping.trials(cfg, "oracle")) == 110
    assert {t.mode for t in trajectory.trials(cfg, "oracle")} == {"open_loop", "ibvs"}


def _boom(x: int) -> dict[str, Any]:
    if x == 2:
        raise RuntimeError("broken trial")
    return {"x": x}


def test_run_trials_keeps_order_and_isolates_failures() -> None:
    out = run_trials(_boom, [1, 2, 3], workers=1, show_progress=False)
    assert out[0] == {"x": 1} and out[2] == {"x": 3}
    assert "broken trial" in out[1]["error"]


def test_summaries_compute_errors_from_truth() -> None:
    recs: list[dict[str, Any]] = [
        {"target": 1.0, "reported": True, "gt_force": 1.2},
        {"target": 1.0, "reported": True, "gt_force": 0.9},
        {"target": 1.0, "reported": False, "gt_force": 3.0, "reason": "TIMEOUT"}]
    s = force.summarise(recs, (1.0,))
    per = s["per_target"]["1"]
    assert per["mae"] == pytest.approx(0.15) and per["reported"] == 2 and per["trials"] == 3
    assert per["failures"] == ["TIMEOUT"] and s["meets_goal"] is False
    g = grasping.summarise(
        [{"object": "penny", "success": True}, {"object": "penny", "success": False,
                                                 "reason": "EFFORT_LIMIT"}],
        ("penny",), 2)
    assert g["successes"] == 1 and g["per_object"]["penny"]["failures"] == {"EFFORT_LIMIT": 1}
    assert g["goal"] is None
    t = trajectory.summarise([
        {"mode": "open_loop", "status": "SUCCEEDED", "rms_m": 0.012, "max_m": 0.03},
        {"mode": "ibvs", "status": "SUCCEEDED", "rms_m": 0.002, "max_m": 0.005},
    ])
    assert t["meets_goal"] is True and t["ratio"] == pytest.approx(1 / 6)
    assert stats([1.0, float("nan"), 3.0])["mean"] == pytest.approx(2.0)


def test_table_ii_matches_the_paper() -> None:
    assert len(TABLE_II) == 11 and sum(v[1] for v in TABLE_II.values()) == 102
    assert grasping.aperture_for("tape_roll") > 0.036 and grasping.aperture_for("washer") >= 0.045


FULL_GRASP_TIMEOUT = ReproduceConfig.preset(False).grasp_timeout
"""The oracle's penny grasp on this seed takes 36.8 s of frame time: the quick preset's 22 s (and
the 15 s this test used to give it) time out before the hold (the recorded runs)."""


def _finite_numbers(doc: Any) -> list[float]:
    if isinstance(doc, bool) or doc is None or isinstance(doc, str):
        return []
    if isinstance(doc, (int, float)):
        return [float(doc)]
    if isinstance(doc, dict):
        return [v for x in doc.values() for v in _finite_numbers(x)]
    if isinstance(doc, list):
        return [v for x in doc for v in _finite_numbers(x)]
    return []


@pytest.mark.slow
def test_quick_reproduce_writes_a_real_report(tmp_path: Path) -> None:
    import torch

    torch.set_num_threads(1)
    from vpec_skills.cli.reproduce_cmd import ReproduceCommand

    # robot experiments on the oracle (their truth is then checkable against the targets);
    # the estimation experiment always evaluates the bundled model when there is one
    learned = estimator_available("vpecnet", "tendon") is None
    est = "oracle"
    cfg = ReproduceConfig.preset(
        True, estimator=est, with_oracle=False, force_targets=(2.0,), est_sequences=1,
        est_frames=4, traj_side=0.02, traj_speed=0.02, grasp_objects=("penny",),
        grasp_timeout=FULL_GRASP_TIMEOUT, rate=12.0,
    )
    doc = reproduce.run(cfg, tmp_path, show_progress=False)

    saved = json.loads((tmp_path / "report.json").read_text())
    assert set(saved) >= {"config", "machine", "headline", "estimation", "force", "trajectory",
                          "grasping", "timing_s"}
    assert all(math.isfinite(v) for v in _finite_numbers(saved))
    md = (tmp_path / "report.md").read_text()
    for section in ("Headline", "Estimation", "Force control", "Spatial trajectory", "Grasping"):
        assert section in md
    for png in ("results_force.png", "results_trajectory.png", "results_grasping.png"):
        assert (tmp_path / png).stat().st_size > 1000
        assert png in md

    # what the oracle is known to reach on this run (docs/notebook/test-gates-2026-12-23.md:
    # 2.07 N true at the 2 N target, the penny held): the target reported, the true force from
    # the world within 0.3 N of it, the grasp held
    f = doc["force"][est]["trials"][0]
    assert "error" not in f, f
    assert f["status"] == "SUCCEEDED" and f["reported"] is True, f
    assert abs(f["gt_force"] - 2.0) < 0.3, f
    tr = doc["trajectory"][est]["trials"]
    assert {r["mode"] for r in tr} == {"open_loop", "ibvs"}
    assert all("error" not in r for r in tr), tr
    g = doc["grasping"][est]["trials"][0]
    assert "error" not in g, g
    assert g["object"] == "penny" and g["success"] is True, g
    assert g["gt_held"] is True and g["gt_object_z"] > 0, g
    assert doc["headline"] and reproduce.headline_text(doc)
    if learned:
        m = doc["estimation"]["grippers"]["tendon"]["metrics"]
        assert 0 <= m["contact_iou"] <= 1 and m["frames"] == 4
    else:
        assert doc["estimation"]["grippers"]["tendon"]["available"] is False

    parser = __import__("argparse").ArgumentParser()
    ReproduceCommand().add_arguments(parser)
    args = parser.parse_args(["--quick", "--out", str(tmp_path / "x"), "--seed", "4",
                              "--estimator", "oracle", "--only", "force,grasping"])
    assert args.quick and args.seed == 4 and args.only == "force,grasping"


def _doc(est: str, mae_force: float) -> dict[str, Any]:
    cfg = ReproduceConfig.preset(True, estimator=est, experiments=("force",))
    recs = [{"estimator": est, "target": 1.0, "reported": True, "gt_force": 1.0 + mae_force}]
    return {"config": cfg.to_dict(), "machine": {"cpu": "x", "cores": 2}, "started": "s",
            "finished": "f", "estimators": [est], "unavailable": {},
            "timing_s": {"force": 1.0, "total": 1.0},
            "force": {est: {"trials": recs, "summary": force.summarise(recs, (1.0,))}}}


def test_merge_combines_runs_per_estimator(tmp_path: Path) -> None:
    paths: list[str | Path] = []
    for est, err in (("vpecnet", 0.2), ("oracle", 0.05)):
        p = tmp_path / est / "report.json"
        p.parent.mkdir()
        p.write_text(json.dumps(_doc(est, err)))
        paths.append(p)
    # the oracle run was stopped during grasping: its trial log holds two grasps
    log = tmp_path / "oracle" / "trials_grasping_oracle.jsonl"
    log.write_text("".join(json.dumps({"object": "penny", "success": ok, "reason": r}) + "\n"
                           for ok, r in ((True, "OK"), (False, "DROPPED"))))
    doc = reproduce.merge(paths, tmp_path / "merged")
    assert doc["grasping"]["oracle"]["summary"]["per_object"]["penny"]["successes"] == 1
    assert doc["partial"] == {"run 2: grasping [oracle]": 2}
    assert list(doc["force"]) == ["vpecnet", "oracle"]
    assert doc["force"]["vpecnet"]["summary"]["mae_1_to_5"] == pytest.approx(0.2)
    md = (tmp_path / "merged" / "report.md").read_text()
    assert "run 2: estimator oracle" in md and "| force control | vpecnet |" in md
    assert "stopped part-way" in md and "DROPPED x1" in md
    assert (tmp_path / "merged" / "results_force.png").stat().st_size > 1000


@pytest.mark.slow
def test_an_interrupted_reproduce_keeps_its_report(tmp_path: Path) -> None:
    """Ctrl-C after the first trial: exit 130, the report so far CANCELLED (INTERRUPTED)."""
    import signal

    from killing import finish, spawn_vpec, wait_for_lines

    out = tmp_path / "rep"
    proc = spawn_vpec("reproduce", "--quick", "--only", "force", "--estimator", "oracle",
                      "--out", str(out), "--json")
    wait_for_lines(proc, out / "trials_force_oracle.jsonl", 1)
    proc.send_signal(signal.SIGINT)
    rc, stdout, _ = finish(proc)
    assert rc == 130
    assert json.loads(stdout)["reason"] == "INTERRUPTED"
    doc = json.loads((out / "report.json").read_text())
    assert (doc["status"], doc["reason"]) == ("CANCELLED", "INTERRUPTED")
    assert doc["interrupted"]["signal"] == "SIGINT"
    assert doc["partial"]["force [oracle]"] >= 1
    assert len(doc["force"]["oracle"]["trials"]) == doc["partial"]["force [oracle]"]
    assert "interrupted** by SIGINT" in (out / "report.md").read_text()


def test_recover_drops_a_torn_last_trial(tmp_path: Path) -> None:
    cfg = ReproduceConfig.preset(True, experiments=("force",), estimator="oracle")
    (tmp_path / "report.json").write_text(json.dumps({"config": cfg.to_dict()}))
    whole = json.dumps({"target": 1.0, "seed": 1, "final_error": 0.1})
    (tmp_path / "trials_force_oracle.jsonl").write_text(whole + "\n" + whole[:20])
    doc = reproduce.recover(tmp_path)
    assert doc["partial"] == {"force [oracle]": 1}


def test_learned_backend_names_where_the_bundled_model_runs() -> None:
    from vpec_skills.experiments.common import learned_backend

    backend = learned_backend("tendon")
    if estimator_available("vpecnet", "tendon") is None:
        assert backend in ("torch", "onnxruntime", "openvino")
    else:
        assert backend is None
