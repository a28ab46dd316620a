"""The learned loop in closed loop on the bundled tendon model: CI's check of what the project
claims (:mod:`vpec_skills.experiments.loop_check`).

Seeds 4501 and 4502 (``vpec reproduce`` run seeds no one tuned, trained or selected on) each
give force control at first contact and at 1-5 N, one square traced with IBVS and one penny
grasp, in the simulated world on the honest clock (12 Hz, the bundled estimator's latency),
judged by the world's ground truth. Thresholds: docs/notebook/learned-loop-ci-2026-12-23.md.

``VPEC_LOOP_DEGRADE`` runs the same tests on a deliberately degraded copy of the model, to show
that they can fail: ``scale:F`` (its force calibration times F: the pressure image and the
force read F times what the model says), ``blank`` (a calibration to 0 N: no pressure, ever),
``broken`` (a checkpoint of garbage bytes, which does not load).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest
import torch
from vpec_vpecnet.checkpoint import bundled_path, read_checkpoint

from vpec_skills.errors import InvalidInputError
from vpec_skills.experiments import loop_check
from vpec_skills.experiments.common import learned_estimator
from vpec_skills.force_calibration import ForceCalibration

SEEDS = (4501, 4502)
WORKERS = 2
"""Trials run in two processes, one per CI core."""
DEGRADE_ENV = "VPEC_LOOP_DEGRADE"

PRESSES = 10
"""Force trials at 1-5 N over the two seeds; every one must report its target (run 2: 10)."""
MAX_FORCE_MAE_N = 0.62
"""Mean |true - target| of the presses (run 2: 0.37 N, plus 0.25 N)."""
MAX_FORCE_ERROR_N = 1.12
"""Worst |true - target| of a press (run 2: 0.62 N, plus 0.5 N)."""
MAX_OVERSHOOT_N = 0.89
"""Worst true peak over the target during a press (run 2: 0.39 N, plus 0.5 N)."""
MAX_FIRST_CONTACT_N = 1.84
"""True force on the frame the skill first reports contact (run 2: 0.66 and 1.34 N, plus 0.5 N
on the worse)."""
VISUAL_RATIO = (0.84, 1.14)
"""The camera's summed force over the summed true force at the settled presses: run 2's 0.990
within 15 %, so a 25 % scale error of the model crosses it by 10 points."""
MIN_VISUAL_CONTACT = 0.8
"""Least fraction of a settled press's frames on which the camera sees contact (run 2: 1.0)."""
MAX_COP_ERROR_M = 0.033
"""Worst mean distance of the camera's centre of pressure to the true one over a settled press
(run 2: 21.8 mm, times 1.5)."""
MIN_SQUARE_DONE = 0.95
"""The whole square by the nearest-point measure (run 2's traced square: 0.98)."""
MAX_SQUARE_RMS_M = 0.0115
"""True RMS distance of the traced path to the square (run 2: 7.7 mm, times 1.5)."""
MAX_DETECTION_PX = 5.0
"""The detector's centroid lies this close (px) to the true penny (run 2: 0.71 and 0.74 px)."""
SQUARE_4502 = ("seed 4502 ends BAD_INPUT: the fused contact came from the mechanics, the camera "
               "shows no contact point within point_wait of the settled press, and TracePath's "
               "kinematic Jacobian needs it (docs/notebook/learned-loop-ci-2026-12-23.md, run 2; "
               "tendon-mechanical-2026-12-24.md)")


def degraded_model(how: str, folder: Path) -> tuple[tuple[str, str], ...]:
    """A degraded copy of the bundled tendon model in ``folder``, as ``models`` pairs."""
    dest = folder / f"tendon_{how.replace(':', '_')}.pt"
    if how == "broken":
        dest.write_bytes(b"not a checkpoint\x00" * 64)
        return (("tendon", str(dest)),)
    ck = read_checkpoint(bundled_path("tendon", "light"))
    ck.pop("path", None)
    cal = ForceCalibration.from_dict(ck["force_calibration"])
    if how == "blank":
        factor = 0.0
    elif how.startswith("scale:"):
        factor = float(how.split(":", 1)[1])
    else:
        raise InvalidInputError(f"{DEGRADE_ENV}={how!r}: use scale:F, blank or broken")
    doc = cal.to_dict()
    doc["true"] = [v * factor for v in cal.true]
    doc["source"] = f"{cal.source} ({how})"
    ck["force_calibration"] = doc
    torch.save(ck, dest)
    return (("tendon", str(dest)),)


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> tuple[tuple[str, str], ...]:
    how = os.environ.get(DEGRADE_ENV, "")
    return degraded_model(how, tmp_path_factory.mktemp("model")) if how else ()


@pytest.fixture(scope="module")
def loop(models: tuple[tuple[str, str], ...]) -> dict[str, Any]:
    """The check's figures, run once for the module; a model that does not load stops it here,
    an error of every test that needs it (never a skip)."""
    learned_estimator("tendon", "light", models)
    figures = loop_check.figures(loop_check.run(SEEDS, models, WORKERS))
    print(json.dumps(figures, indent=1, default=str))
    return figures


def test_the_model_loads(models: tuple[tuple[str, str], ...]) -> None:
    est = learned_estimator("tendon", "light", models)
    assert est.force_calibration is not None  # type: ignore[attr-defined]


@pytest.mark.slow
def test_force_control_reaches_the_targets(loop: dict[str, Any]) -> None:
    f = loop["force"]
    assert loop["errors"] == []
    assert f["pressed"] == PRESSES and f["reported"] == PRESSES, f["endings"]
    assert f["mae"] <= MAX_FORCE_MAE_N, f["true"]
    assert f["max_error"] <= MAX_FORCE_ERROR_N, f["true"]
    assert f["max_overshoot"] <= MAX_OVERSHOOT_N, f["true"]


@pytest.mark.slow
def test_first_contact_is_light_and_seen(loop: dict[str, Any]) -> None:
    f, cam = loop["force"], loop["camera"]
    assert loop["errors"] == []
    assert f["first_contact_reported"] == len(SEEDS), f
    assert all(g is not None and g <= MAX_FIRST_CONTACT_N for g in f["first_contact"]), f
    assert cam["first_contact_seen"] == [1.0] * len(SEEDS), cam


@pytest.mark.slow
def test_the_models_force_at_the_settled_press(loop: dict[str, Any]) -> None:
    cam = loop["camera"]
    assert loop["errors"] == []
    assert cam["settled"] == PRESSES, cam
    lo, hi = VISUAL_RATIO
    assert cam["visual_ratio"] is not None and lo <= cam["visual_ratio"] <= hi, cam


@pytest.mark.slow
def test_the_model_sees_the_press_where_it_is(loop: dict[str, Any]) -> None:
    cam = loop["camera"]
    assert loop["errors"] == []
    assert cam["visual_contact"] is not None and cam["visual_contact"] >= MIN_VISUAL_CONTACT, cam
    assert cam["cop_measured"] == PRESSES, cam
    assert cam["visual_cop_error_m"] <= MAX_COP_ERROR_M, cam


@pytest.mark.slow
@pytest.mark.parametrize("run", [
    pytest.param(0, id="seed4501"),
    pytest.param(1, id="seed4502", marks=pytest.mark.xfail(strict=True, reason=SQUARE_4502)),
])
def test_the_square_with_ibvs(loop: dict[str, Any], run: int) -> None:
    assert loop["errors"] == []
    square = loop["trace"][run]
    assert square["reason"] == "OK", square
    assert square["completed"] >= MIN_SQUARE_DONE, square
    assert square["rms_m"] <= MAX_SQUARE_RMS_M, square


@pytest.mark.slow
def test_the_penny_is_held(loop: dict[str, Any]) -> None:
    assert loop["errors"] == []
    grasps = loop["grasp"]
    assert len(grasps) == len(SEEDS)
    for g in grasps:
        assert g["success"] is True and g["reason"] == "OK", grasps
        assert g["detection_error_px"] is not None, grasps
        assert g["detection_error_px"] < MAX_DETECTION_PX, grasps
