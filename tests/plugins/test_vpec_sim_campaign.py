"""The simulated capture campaign: its plan, the 80/20 split by sequence, recording, resume."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from vpec_sim.campaign import ACTIONS, CampaignConfig, campaign_info, plan, run_campaign, split

from vpec_skills.data.sequence import SequenceReader
from vpec_skills.errors import InvalidInputError


def test_plan_covers_the_protocol() -> None:
    specs = plan(CampaignConfig(out="", sequences=24))
    assert len(specs) == 48
    for g in ("tendon", "pneumatic"):
        mine = [s for s in specs if s.gripper == g]
        assert {(s.action, s.force, s.speed) for s in mine} == {
            (a, f, v) for a in ACTIONS for f in ("light", "medium", "hard")
            for v in ("slow", "fast")
        }
        assert {(s.action, s.lighting) for s in mine} == {
            (a, li) for a in ACTIONS for li in ("both", "left", "right")
        }
    assert len({s.seed for s in specs}) == 48


def test_split_is_80_20_by_sequence_over_every_action() -> None:
    specs = plan(CampaignConfig(out="", sequences=24))
    sp = split(specs, 0.2, seed=0)
    assert len(sp["test"]) == 10 and len(sp["train"]) == 38
    assert not set(sp["test"]) & set(sp["train"])
    for g in ("tendon", "pneumatic"):
        acts = {n.split("_")[1] for n in sp["test"] if n.startswith(g)}
        assert acts == set(ACTIONS)
    assert split(specs, 0.2, seed=0) == sp


@pytest.mark.slow
def test_records_readable_sequences_and_resumes(tmp_path: Path) -> None:
    cfg = CampaignConfig(out=str(tmp_path), grippers=["tendon"], sequences=2, frames=30,
                         cameras=1, show_progress=False, test_fraction=0.5)
    res = run_campaign(cfg)
    assert res["recorded"] == 2 and res["train"] == 1 and res["test"] == 1
    contact = next(r for r in res["results"] if r["name"].split("_")[1] == "make-contact")
    assert contact["max_force_n"] > 0.1
    sp = json.loads((tmp_path / "split.json").read_text())
    r = SequenceReader(tmp_path / sp["train"][0])
    assert (r.num_frames, r.num_cameras, r.gripper) == (30, 1, "tendon")
    assert r.extra["action"] in ACTIONS
    assert np.diff(r.timesteps).min() == pytest.approx(0.1)
    f = r.frame(0, 0)
    assert f.image.shape == (384, 480, 3) and f.homography is not None
    assert campaign_info(tmp_path)["parts"]["tendon/train"]["frames"] == 30
    with pytest.raises(InvalidInputError, match="--resume"):
        run_campaign(cfg)
    cfg.resume = True
    assert run_campaign(cfg)["skipped"] == 2
    cfg.frames = 5
    with pytest.raises(InvalidInputError, match="other settings"):
        run_campaign(cfg)
