"""The closed loop on the bundled tendon model, reduced: CI's guard on the run in docs/results.md.

Force control at 1, 3 and 5 N and the penny grasp, each on two seeds, in the simulated world on
the honest clock (12 Hz, the bundled estimator's latency), judged by the world's ground truth.
The thresholds come from the complete ``vpec reproduce`` run that docs/results.md reports; they
catch a loop that regressed (a model, a calibration or a skill change), not the paper's goals,
which that run does not yet meet.
"""

from __future__ import annotations

from typing import Any

import pytest

from vpec_skills.experiments import force, grasping
from vpec_skills.experiments.common import ReproduceConfig, estimator_available, run_trials

LOOP_SEEDS = (1, 2)
WORKERS = 2
"""Trials run in two processes, one per CI core."""
TARGETS = (1.0, 3.0, 5.0)
MAX_FORCE_ERROR_N = 3.5
"""Largest |true - target| of a reported force trial (the report run's worst: 3.0 N)."""
MIN_FORCE_REPORTED = 4
"""Of the six force trials, at least this many report their target (the report run: 13 of 15 at
1, 3 and 5 N)."""
MAX_FORCE_MAE_N = 1.2
"""Mean |true - target| over the reported force trials: the report run's 0.56 N; the bundled
weights without their force calibration score 1.3 N."""
MAX_DETECTION_PX = 5.0
"""The detector's centroid lies this close (px) to the true penny (the report run: 0.7 px)."""
PENNY_ENDS = {"OK", "EFFORT_LIMIT", "FORCE_LIMIT", "CONTACT_LOST", "NOT_GRASPED", "DROPPED",
              "TIMEOUT", "NOT_HELD_GT"}
"""How a penny grasp on the learned estimate may end. The report run held none of its pennies
(each ended EFFORT_LIMIT while probing), so two seeds cannot demand a hold; they demand that
the penny is found where it lies, touched, and that the grasp ends with one of these typed
reasons."""


def _config(seed: int, **kw: Any) -> ReproduceConfig:
    return ReproduceConfig.preset(False, seed=seed, with_oracle=False, **kw)


@pytest.fixture(scope="module", autouse=True)
def _bundled_model() -> None:
    why = estimator_available("vpecnet", "tendon")
    if why is not None:
        pytest.skip(f"no bundled tendon model: {why}")


@pytest.mark.slow
def test_force_control_on_the_bundled_model() -> None:
    specs = [t for seed in LOOP_SEEDS
             for t in force.trials(_config(seed, experiments=("force",), force_targets=TARGETS,
                                           force_trials=1), "vpecnet")]
    recs = run_trials(force.run_trial, specs, WORKERS, show_progress=False)
    brief = [(r["target"], r.get("reason"), r.get("gt_force")) for r in recs]
    assert all("error" not in r for r in recs), recs
    reported = [r for r in recs if r["reported"]]
    assert len(reported) >= MIN_FORCE_REPORTED, brief
    errors = [abs(r["gt_force"] - r["target"]) for r in reported]
    assert max(errors) <= MAX_FORCE_ERROR_N, brief
    assert sum(errors) / len(errors) <= MAX_FORCE_MAE_N, brief
    for r in recs:
        assert r["gt_force"] is not None and r["gt_force"] > force.NO_CONTACT_N, brief


@pytest.mark.slow
def test_penny_grasp_on_the_bundled_model() -> None:
    specs = [t for seed in LOOP_SEEDS
             for t in grasping.trials(_config(seed, experiments=("grasping",),
                                              grasp_objects=("penny",), grasp_trials=1),
                                      "vpecnet")]
    recs = run_trials(grasping.run_trial, specs, WORKERS, show_progress=False)
    brief = [(r.get("reason"), r.get("phase_reached")) for r in recs]
    assert all("error" not in r for r in recs), recs
    assert all(r["reason"] in PENNY_ENDS for r in recs), brief
    assert all(r["phase_reached"] not in (None, "detect") for r in recs), brief
    assert all(r["detection_error_px"] is not None and r["detection_error_px"] < MAX_DETECTION_PX
               for r in recs), brief
