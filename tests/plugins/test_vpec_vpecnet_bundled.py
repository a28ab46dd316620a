"""The bundled models reach the paper's Table I on freshly generated held-out simulated frames."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from vpec_vpecnet.checkpoint import bundled_path, load_model
from vpec_vpecnet.dataset import split_sequences
from vpec_vpecnet.evaluate import PAPER_TABLE_I, eval_dataset, evaluate_model

from vpec_skills.types import GRIPPERS

HELDOUT_SEED = 90_001
"""Not a seed any training campaign uses, so these sequences are new to the model."""


@pytest.mark.slow
@pytest.mark.parametrize("gripper", GRIPPERS)
def test_bundled_model_meets_table_i(gripper: str, tmp_path: Path) -> None:
    path = bundled_path(gripper, "light")
    if not path.is_file():
        pytest.skip(f"no bundled light model for the {gripper} gripper yet ({path})")
    from vpec_sim.campaign import CampaignConfig, run_campaign

    torch.set_num_threads(2)
    model, ck = load_model(path)
    assert ck["gripper"] == gripper
    assert path.stat().st_size <= 10 * 1024 * 1024
    run_campaign(CampaignConfig(out=str(tmp_path), grippers=[gripper], sequences=4, frames=30,
                                cameras=2, seed=HELDOUT_SEED, test_fraction=1.0,
                                show_progress=False))
    ds = eval_dataset(split_sequences(tmp_path, "test"), model, gripper)
    assert len(ds) == 240
    res = evaluate_model(model, ds, gripper, show_progress=False)
    ref = PAPER_TABLE_I[gripper]
    for key in ("temporal_accuracy", "contact_iou", "volumetric_iou"):
        assert res[key] >= ref[key], f"{gripper} {key}: {res[key]:.3f} < paper {ref[key]:.3f}"
