"""The bundled models on freshly generated held-out simulated frames: the paper's Table I, and
a floor that catches a broken or mis-packaged model."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from vpec_vpecnet.checkpoint import bundled_models, bundled_path, load_model, read_checkpoint
from vpec_vpecnet.dataset import split_sequences
from vpec_vpecnet.decode import resolve, resolve_gate, resolve_magnitude
from vpec_vpecnet.evaluate import PAPER_TABLE_I, eval_dataset, evaluate_model
from vpec_vpecnet.heldout import FRESH_FRAMES, fresh_heldout

from vpec_skills.types import GRIPPERS

FLOOR = {"contact_iou": 0.10, "volumetric_iou": 0.05}
"""About an eighth of the shipped models' contact IoU and a twelfth of their volumetric IoU on
these frames with their tuned decoding (docs/estimation.md), and far above a blind model
(exactly 0): it catches a broken, blank, mis-packaged or badly regressed model."""

SHORT_OF_TABLE_I: dict[str, str] = {
    "pneumatic": "with the honest cues (no footprint over the true contact patch) the retrained "
    "model reads 95.4 / 65.2 / 47.0 % on this draw against Table I's 95.1 / 63.3 / 52.0 %: "
    "short in volumetric IoU, and it misses most touches under 0.5 N "
    "(docs/notebook/honest-cues-2026-12-24.md)",
}
"""Grippers whose bundled model is known to fall short of Table I, and why."""

SHORT_RECORDED = {"pneumatic": {"temporal_accuracy": 0.954, "contact_iou": 0.652,
                                "volumetric_iou": 0.470}}
"""What those models read on this draw when they were bundled (2026-12-24, the notebook
above); each must keep it, to half a point, while it falls short of Table I."""

_cache: dict[str, dict[str, float]] = {}


def _heldout_metrics(gripper: str, tmp: Path) -> dict[str, float]:
    if gripper in _cache:
        return _cache[gripper]
    path = bundled_path(gripper, "light")
    assert path.is_file(), f"the bundled light model for {gripper} is missing ({path})"
    torch.set_num_threads(2)
    model, ck = load_model(path)
    assert ck["gripper"] == gripper
    assert path.stat().st_size <= 10 * 1024 * 1024
    ds = eval_dataset(split_sequences(fresh_heldout(gripper, tmp, workers=2), "test", gripper),
                      model, gripper)
    assert len(ds) == FRESH_FRAMES
    _cache[gripper] = evaluate_model(model, ds, gripper, show_progress=False,
                                     decode=resolve("auto", ck),
                                     magnitude=resolve_magnitude("auto", ck),
                                     frame_gate=resolve_gate("auto", ck))
    return _cache[gripper]


@pytest.mark.parametrize("gripper", GRIPPERS)
def test_every_gripper_ships_its_bundled_model(gripper: str) -> None:
    """A missing or foreign model file fails (it never skips): the package is mis-packaged."""
    path = bundled_path(gripper, "light")
    assert path.is_file(), f"the bundled light model for {gripper} is missing ({path})"
    assert path in bundled_models()
    ck = read_checkpoint(path)
    assert ck["gripper"] == gripper and ck["variant"] == "light"


@pytest.mark.slow
@pytest.mark.parametrize("gripper", GRIPPERS)
def test_bundled_model_is_not_blind(gripper: str, tmp_path_factory: pytest.TempPathFactory) -> None:
    res = _heldout_metrics(gripper, tmp_path_factory.mktemp(f"heldout_{gripper}"))
    for key, floor in FLOOR.items():
        assert res[key] >= floor, f"{gripper} {key}: {res[key]:.3f} < floor {floor}"


@pytest.mark.slow
@pytest.mark.parametrize("gripper", [
    pytest.param(g, marks=pytest.mark.xfail(strict=False, reason=SHORT_OF_TABLE_I[g]))
    if g in SHORT_OF_TABLE_I else g
    for g in GRIPPERS
])
def test_bundled_model_meets_table_i(gripper: str,
                                     tmp_path_factory: pytest.TempPathFactory) -> None:
    res = _heldout_metrics(gripper, tmp_path_factory.mktemp(f"heldout_{gripper}"))
    ref = PAPER_TABLE_I[gripper]
    for key in ("temporal_accuracy", "contact_iou", "volumetric_iou"):
        assert res[key] >= ref[key], f"{gripper} {key}: {res[key]:.3f} < paper {ref[key]:.3f}"


@pytest.mark.slow
@pytest.mark.parametrize("gripper", sorted(SHORT_OF_TABLE_I))
def test_a_model_short_of_table_i_keeps_its_recorded_figures(
        gripper: str, tmp_path_factory: pytest.TempPathFactory) -> None:
    res = _heldout_metrics(gripper, tmp_path_factory.mktemp(f"heldout_{gripper}"))
    for key, recorded in SHORT_RECORDED[gripper].items():
        assert res[key] >= recorded - 0.005, f"{gripper} {key}: {res[key]:.3f} < {recorded}"
