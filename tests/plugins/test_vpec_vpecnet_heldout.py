"""The fresh held-out draw: its layout, and that it spans the campaign's plan."""

from __future__ import annotations

from pathlib import Path

import pytest
from vpec_vpecnet.heldout import (
    FRESH_CAMERAS,
    FRESH_FRAMES,
    FRESH_IMAGE_SIZE,
    FRESH_SEQUENCES,
    MIN_STRIDE,
    SPAN_TICKS,
    fresh_heldout,
    fresh_layout,
)

from vpec_skills.data.sequence import SequenceReader
from vpec_skills.errors import InvalidInputError


def test_default_layout_is_a_few_hundred_frames_over_three_seconds() -> None:
    per, stride = fresh_layout(FRESH_FRAMES, FRESH_SEQUENCES)
    assert per * FRESH_CAMERAS * FRESH_SEQUENCES == FRESH_FRAMES
    assert (per - 1) * stride < SPAN_TICKS <= per * stride


@pytest.mark.parametrize(("frames", "sequences", "expected"),
                         [(400, 4, (25, MIN_STRIDE)), (4, 1, (1, SPAN_TICKS)), (8, 1, (2, 45))])
def test_layout_rounds_up_and_keeps_the_campaign_stride(
    frames: int, sequences: int, expected: tuple[int, int]
) -> None:
    assert fresh_layout(frames, sequences) == expected


@pytest.mark.parametrize(("frames", "sequences", "named"),
                         [(0, 24, "frames"), (480, 0, "sequences")])
def test_layout_refuses_empty_draws(frames: int, sequences: int, named: str) -> None:
    with pytest.raises(InvalidInputError, match=named):
        fresh_layout(frames, sequences)


def test_fresh_draw_spans_the_plan(tmp_path: Path) -> None:
    """A full cycle meets every action, force level, speed and lighting."""
    from vpec_sim.campaign import (
        ACTIONS,
        FORCE_LEVELS,
        LIGHTINGS,
        SPEEDS,
        CampaignConfig,
        plan,
    )

    specs = plan(CampaignConfig(out=str(tmp_path), grippers=["tendon"],
                                sequences=FRESH_SEQUENCES))
    assert len(specs) == FRESH_SEQUENCES
    assert {(s.action, s.force, s.speed) for s in specs} == {
        (a, f, v) for a in ACTIONS for f in FORCE_LEVELS for v in SPEEDS}
    assert {s.lighting for s in specs} == set(LIGHTINGS)


@pytest.mark.slow
def test_fresh_heldout_records_its_layout(tmp_path: Path) -> None:
    root = fresh_heldout("pneumatic", tmp_path / "h", sequences=2, frames=2)
    seqs = sorted((root / "pneumatic").iterdir())
    assert len(seqs) == 2
    r = SequenceReader(seqs[0])
    assert (r.num_frames, r.num_cameras) == (2, FRESH_CAMERAS)
    assert r.extra["stride_ticks"] == SPAN_TICKS // 2
    assert r.timesteps[1] - r.timesteps[0] == pytest.approx(SPAN_TICKS // 2 / 30.0, abs=1e-6)
    assert r.frame(0, 0).image.shape == (FRESH_IMAGE_SIZE[1], FRESH_IMAGE_SIZE[0], 3)
    small = fresh_heldout("pneumatic", tmp_path / "s", sequences=1, frames=1,
                          image_size=(480, 384))
    assert SequenceReader(next((small / "pneumatic").iterdir())).frame(0, 0).image.shape == (
        384, 480, 3)


def test_fresh_frames_come_from_a_data_set_source() -> None:
    from vpec_vpecnet.heldout import dataset_source

    from vpec_skills.interfaces import DatasetSource

    assert isinstance(dataset_source(), DatasetSource)
    with pytest.raises(InvalidInputError, match="pass --data instead"):
        dataset_source("no_such_source")


def test_fresh_heldout_names_a_missing_source(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match="'nowhere'"):
        fresh_heldout("tendon", tmp_path, sequences=1, frames=1, source="nowhere")
