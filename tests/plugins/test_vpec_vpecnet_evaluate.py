"""Evaluation: VPEC's metrics on crops at 480 x 384, the Table I comparison and its table."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from vpec_vpecnet.dataset import PressureCrops, split_sequences
from vpec_vpecnet.evaluate import (
    PAPER_TABLE_I,
    eval_dataset,
    evaluate_by_force,
    evaluate_model,
    format_by_force,
    format_table,
    meets_table_i,
    resolution_bound,
)
from vpec_vpecnet.model import FPN, build_light
from vpecnet_synthetic import make_sequences

from vpec_skills.errors import InvalidInputError

torch.set_num_threads(1)


class _Oracle(FPN):
    """Predicts the true classes (from the dataset) so the metrics must come out perfect."""

    ds: PressureCrops
    order: list[int]
    i: int

    def __init__(self, ds: PressureCrops) -> None:
        net = build_light(input_size=(64, 48))
        super().__init__(net.encoder, (3, 16, 24, 32, 64, 96), input_size=(64, 48),
                         variant="light", stride=16, pyramid_channels=48,
                         segmentation_channels=32, gn_groups=8)
        self.ds, self.i, self.order = ds, 0, list(range(len(ds)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = []
        for _ in range(x.shape[0]):
            _, y = self.ds[self.order[self.i]]
            self.i += 1
            out.append(torch.nn.functional.one_hot(y, 9).permute(2, 0, 1).float() * 10)
        return torch.stack(out)


def test_metrics_of_a_perfect_and_a_blind_model(tmp_path: Path) -> None:
    seqs = split_sequences(make_sequences(tmp_path), "test")
    ds = eval_dataset(seqs, build_light(input_size=(64, 48)), "tendon")
    assert ds.target_size == (480, 384) and len(ds) == 18
    truth = PressureCrops(seqs, (480, 384), "tendon")
    oracle = _Oracle(truth)
    res = evaluate_model(oracle, ds, "tendon", show_progress=False)
    assert res["temporal_accuracy"] == 1.0
    assert res["contact_iou"] > 0.95 and res["volumetric_iou"] > 0.6
    blind = build_light(input_size=(64, 48))
    head: Any = blind.segmentation_head
    with torch.no_grad():
        head[0].bias.copy_(torch.tensor([9.0, 0, 0, 0, 0, 0, 0, 0, 0]))
    res0 = evaluate_model(blind, ds, "tendon", show_progress=False)
    assert res0["contact_iou"] == 0.0 and res0["volumetric_iou"] == 0.0
    assert 0 < res0["temporal_accuracy"] < 1
    assert res0["mae_pa"] > res["mae_pa"]


def test_errors_by_force_put_each_frame_in_its_band(tmp_path: Path) -> None:
    seqs = split_sequences(make_sequences(tmp_path), "test")
    ds = eval_dataset(seqs, build_light(input_size=(64, 48)), "tendon")
    oracle = _Oracle(PressureCrops(seqs, (480, 384), "tendon"))
    res, rows = evaluate_by_force(oracle, ds, "tendon", show_progress=False, edges_n=(0.5, 2.0))
    assert res["temporal_accuracy"] == 1.0
    assert [(r.get("from_n"), r.get("to_n")) for r in rows] == [(0.0, 0.5), (0.5, 2.0),
                                                              (2.0, None), (None, None)]
    assert sum(r["frames"] for r in rows) == len(ds)
    assert all(r.get("missed", 0) == 0 and r.get("phantoms", 0) == 0 for r in rows)
    forces = [ds.sensor_force(i) for i in range(len(ds))]
    touched = [f for i, f in enumerate(forces) if ds.raw(i)[1].max() >= 1000.0]
    assert [r["frames"] for r in rows[:3]] == [sum(f < 0.5 for f in touched),
                                               sum(0.5 <= f < 2.0 for f in touched),
                                               sum(f >= 2.0 for f in touched)]
    assert rows[3]["frames"] == len(ds) - len(touched) > 0

    blind = build_light(input_size=(64, 48))
    head: Any = blind.segmentation_head
    with torch.no_grad():
        head[0].bias.copy_(torch.tensor([9.0, 0, 0, 0, 0, 0, 0, 0, 0]))
    res0, rows0 = evaluate_by_force(blind, ds, "tendon", show_progress=False)
    assert res0 == evaluate_model(blind, ds, "tendon", show_progress=False)
    assert all(r["missed"] == r["frames"] for r in rows0[:-1]) and rows0[-1]["phantoms"] == 0
    text = format_by_force(rows0)
    assert ">= 3" in text and "no contact" in text and "(100%)" in text
    with pytest.raises(InvalidInputError, match="increasing"):
        evaluate_by_force(blind, ds, "tendon", show_progress=False, edges_n=(1.0, 0.5))


def test_table_i_comparison() -> None:
    ok = {"temporal_accuracy": 0.97, "contact_iou": 0.70, "volumetric_iou": 0.6, "mae_pa": 4.0,
          "frames": 10}
    assert meets_table_i(ok, "tendon") == {"temporal_accuracy": True, "contact_iou": False,
                                           "volumetric_iou": True}
    text = format_table({"tendon": ok})
    assert "95.9%" in text and "70.0%" in text and "paper" in text
    assert PAPER_TABLE_I["pneumatic"]["contact_iou"] == pytest.approx(0.633)
    assert np.isfinite(PAPER_TABLE_I["tendon"]["mae_pa"])


def test_resolution_bound_falls_with_the_logit_grid(tmp_path: Path) -> None:
    """A full-resolution grid reproduces the truth's contact; coarse grids lose the fingertips."""
    seqs = split_sequences(make_sequences(tmp_path), "test")
    ds = eval_dataset(seqs, build_light(input_size=(64, 48)), "tendon")
    fine = resolution_bound(ds, "tendon", (480, 384))
    assert fine["contact_iou"] == pytest.approx(1.0) and fine["temporal_accuracy"] == 1.0
    ious = [resolution_bound(ds, "tendon", g)["contact_iou"]
            for g in ((120, 96), (60, 48), (15, 12))]
    assert 1.0 >= ious[0] >= ious[1] > ious[2]


def test_force_error_judges_the_estimates_total_force_in_the_band(tmp_path: Path) -> None:
    """An estimator that reads 0.5 N high has a force MAE and bias of 0.5 N; frames whose true
    force lies outside the band are left out."""
    from vpec_vpecnet.evaluate import force_error

    from vpec_skills.data.sequence import SequenceReader
    from vpec_skills.types import Frame, PressureImage

    root = make_sequences(tmp_path / "d", n=2, frames=5)
    seqs = sorted(root.glob("seq*"))
    truth = {(str(s), t): float(SequenceReader(s).sensor_frame(t).force)
             for s in seqs for t in range(5)}
    by_time = {(str(s), SequenceReader(s).timesteps[t]): f for (s, t), f in truth.items()}
    current: list[str] = []

    def estimate(frame: Frame) -> PressureImage:
        f = by_time[(current[0], frame.timestamp)] + 0.5
        return PressureImage(np.array([[f]]), np.eye(3), np.ones((1, 1)), frame.timestamp)

    forces = sorted(truth.values())
    band = (0.5 * (forces[2] + forces[3]), max(forces) + 1.0)
    judged = 0
    for s in seqs:
        current[:] = [str(s)]
        res = force_error(estimate, [s], band_n=band)
        n = sum(band[0] <= f <= band[1] for (q, _), f in truth.items() if q == str(s))
        assert res["force_frames"] == n
        judged += n
        if n:
            assert res["force_mae_n"] == pytest.approx(0.5)
            assert res["force_bias_n"] == pytest.approx(0.5)
    assert 0 < judged < len(truth)
    assert np.isnan(force_error(estimate, seqs[:1], band_n=(1e6, 2e6))["force_mae_n"])
