"""The simulated capture campaign: its plan, the 80/20 split by sequence, recording, resume."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from vpec_sim.campaign import ACTIONS, CampaignConfig, campaign_info, plan, run_campaign, split

from vpec_skills.data.sequence import CameraCalibration, SequenceReader, SequenceWriter
from vpec_skills.errors import InvalidInputError
from vpec_skills.types import FloatArray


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
    killed = tmp_path / sp["test"][0]
    w = SequenceWriter(killed, [r.calibration(0)], "tendon")
    w.add([r.image(0, 0)], np.zeros((105, 185)), 0.0)
    assert campaign_info(tmp_path)["unfinished"] == [sp["test"][0]]
    assert not SequenceReader(killed).closed
    cfg.resume = True
    res = run_campaign(cfg)
    assert (res["skipped"], res["recorded"]) == (1, 1), "a killed sequence is redone"
    assert SequenceReader(killed).closed and SequenceReader(killed).num_frames == 30
    assert run_campaign(cfg)["skipped"] == 2
    camp = tmp_path / "campaign.json"
    doc = json.loads(camp.read_text())
    for k in ("approach_m", "hover_m"):
        del doc["config"][k]
    camp.write_text(json.dumps(doc))
    assert run_campaign(cfg)["skipped"] == 2, "a campaign from before the height options resumes"
    cfg.hover_m = (0.01, 0.02)
    with pytest.raises(InvalidInputError, match="other settings"):
        run_campaign(cfg)
    cfg.hover_m = (0.002, 0.012)
    cfg.frames = 5
    with pytest.raises(InvalidInputError, match="other settings"):
        run_campaign(cfg)


@pytest.mark.parametrize(
    ("field", "value"),
    [("approach_m", (0.0, 0.01)), ("approach_m", (0.03, 0.02)), ("hover_m", (0.01, 0.5))],
)
def test_bad_heights_are_refused_by_name(tmp_path: Path, field: str,
                                          value: tuple[float, float]) -> None:
    cfg = CampaignConfig(out=str(tmp_path), sequences=1, show_progress=False)
    setattr(cfg, field, value)
    with pytest.raises(InvalidInputError, match=f"--{field.split('_')[0]}-m"):
        run_campaign(cfg)
    assert not any(tmp_path.iterdir()), "nothing is written before the check"


def test_plan_can_hold_to_chosen_force_levels() -> None:
    default = plan(CampaignConfig(out="", sequences=24, grippers=["tendon"]))
    light = plan(CampaignConfig(out="", sequences=16, grippers=["tendon"],
                                force_levels=("light",)))
    assert {s.force for s in light} == {"light"}
    assert {(s.action, s.speed) for s in light} == {(a, v) for a in ACTIONS
                                                    for v in ("slow", "fast")}
    again = plan(CampaignConfig(out="", sequences=24, grippers=["tendon"],
                                force_levels=("light", "medium", "hard")))
    assert again == default


@pytest.mark.parametrize("levels", [(), ("gentle",), ("light", "light")])
def test_bad_force_levels_are_refused_by_name(tmp_path: Path, levels: tuple[str, ...]) -> None:
    with pytest.raises(InvalidInputError, match="--force-levels"):
        run_campaign(CampaignConfig(out=str(tmp_path / "c"), force_levels=levels,
                                    show_progress=False))
    assert not (tmp_path / "c").exists()


def test_bad_surface_is_refused(tmp_path: Path) -> None:
    with pytest.raises(InvalidInputError, match="--surface"):
        run_campaign(CampaignConfig(out=str(tmp_path), surface="glass", show_progress=False))


@pytest.mark.slow
def test_table_surface_records_pressure_on_a_table_look(tmp_path: Path) -> None:
    cfg = CampaignConfig(out=str(tmp_path), grippers=["tendon"], sequences=1, frames=40,
                         cameras=1, show_progress=False, test_fraction=0.0, surface="table")
    res = run_campaign(cfg)
    assert res["results"][0]["name"].endswith("_table")
    assert res["results"][0]["max_force_n"] > 0.1, "the hidden sensor still measures"
    r = SequenceReader(next(tmp_path.glob("tendon/000_*_table")))
    assert r.extra["surface"] == "table"
    img = r.frame(0, 0).image.astype(float)
    h, w = img.shape[:2]
    assert img[h // 3 : 2 * h // 3, w // 3 : 2 * w // 3].mean() > 120, "no dark pad in view"


def test_plan_carries_the_heights() -> None:
    cfg = CampaignConfig(out="", sequences=2, approach_m=(0.03, 0.05), hover_m=(0.01, 0.04))
    assert {(s.approach_m, s.hover_m) for s in plan(cfg)} == {((0.03, 0.05), (0.01, 0.04))}
    default = plan(CampaignConfig(out="", sequences=2))
    assert [s.seed for s in default] == [s.seed for s in plan(cfg)], "heights leave seeds alone"


@pytest.mark.slow
def test_high_approach_starts_the_gripper_high(tmp_path: Path) -> None:
    """With approaches from 4-5 cm the gripper falls at least 3.5 cm before first contact, and
    the recorded fingertips show it: 4-5 cm up at the start, at the surface in contact."""
    cfg = CampaignConfig(out=str(tmp_path), grippers=["tendon"], sequences=1, frames=60,
                         cameras=1, show_progress=False, test_fraction=0.0,
                         approach_m=(0.04, 0.05))
    run_campaign(cfg)
    r = SequenceReader(next(tmp_path.glob("tendon/000_*")))
    info = r.frame_info
    first = next(i for i, f in enumerate(info) if f["force_n"] > 0.05)
    assert info[0]["positions"]["lift"] - info[first]["positions"]["lift"] > 0.035
    tips = [np.asarray(f["tips_m"]) for f in info]
    assert all(t.shape == (2, 3) for t in tips)
    assert 0.035 < tips[0][:, 2].min() < 0.055
    assert tips[first][:, 2].min() < 0.004


def test_cameras_record_at_the_chosen_size_with_matching_calibration(tmp_path: Path) -> None:
    sizes: dict[int, FloatArray] = {}
    for w, h in ((480, 384), (960, 768)):
        cfg = CampaignConfig(out=str(tmp_path / f"c{w}"), grippers=["tendon"], sequences=1,
                             frames=2, cameras=1, width=w, height=h, show_progress=False,
                             test_fraction=1.0)
        run_campaign(cfg)
        r = SequenceReader(next((tmp_path / f"c{w}" / "tendon").glob("000_*")))
        f = r.frame(0, 0)
        assert f.image.shape == (h, w, 3)
        assert f.homography is not None
        sizes[w] = f.homography
    from vpec_skills.types import apply_homography

    corners = np.array([[0.0, 0.0], [0.2, 0.1], [0.1, 0.05]])
    small = apply_homography(sizes[480], corners)
    large = apply_homography(sizes[960], corners)
    assert np.allclose(large, 2 * small, atol=1.0), "the same view at twice the pixels"


@pytest.mark.parametrize(("w", "h"), [(8, 384), (480, 2000), (4000, 384)])
def test_bad_camera_sizes_are_refused_by_name(tmp_path: Path, w: int, h: int) -> None:
    with pytest.raises(InvalidInputError, match="--width/--height"):
        run_campaign(CampaignConfig(out=str(tmp_path / "c"), width=w, height=h,
                                    show_progress=False))
    assert not (tmp_path / "c").exists()


@pytest.mark.slow
def test_unseen_views_record_drawn_cameras_looks_and_calibrated_homographies(
    tmp_path: Path,
) -> None:
    """A sequence with drawn poses, an evaluation look and imaging records where its cameras
    stood, their imaging, and the homography their ChArUco calibration gave (off the exact one
    by the drawn error: a pixel or so, not tens)."""
    from vpec_sim.views import reserved_azimuth, reserved_look

    from vpec_skills.types import apply_homography

    cfg = CampaignConfig(out=str(tmp_path), grippers=["tendon"], sequences=1, frames=2,
                         cameras=2, width=160, height=128, show_progress=False,
                         test_fraction=1.0, poses="unseen", surface="unseen", imaging="mixed",
                         cues="mechanical")
    run_campaign(cfg)
    r = SequenceReader(next(tmp_path.glob("tendon/000_*_unseen")))
    extra = r.extra
    assert (extra["poses"], extra["imaging"], extra["cues"]) == ("unseen", "mixed", "mechanical")
    for spec, imaging, c in zip(extra["camera_specs"], extra["camera_imaging"], range(2),
                                strict=True):
        az = np.degrees(np.arctan2(spec["pos"][1] - spec["target"][1],
                                   spec["pos"][0] - spec["target"][0]))
        assert reserved_azimuth(float(az))
        assert imaging["profile"] in ("usb", "realsense")
        cal = r.calibration(c)
        assert cal.rvec is not None and cal.tvec is not None
        exact = CameraCalibration.from_pose(cal.K, cv2.Rodrigues(cal.rvec)[0], cal.tvec, 160, 128)
        pts = np.array([[0.03, 0.03], [0.2, 0.03], [0.1, 0.1]])
        err = np.linalg.norm(apply_homography(cal.homography, pts)
                             - apply_homography(exact.homography, pts), axis=1)
        assert 0.01 < err.max() < 5.0
    doc = json.loads((tmp_path / "campaign.json").read_text())
    assert doc["config"]["poses"] == "unseen"
    assert r.frame(1, 0).image.shape == (128, 160, 3)
    assert reserved_look("patterned", (0.5, 0.5, 0.5))
