"""`vpec train`, `vpec evaluate --data`, `vpec estimate IMAGE` end to end on tiny data, and
`vpec export onnx`."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from vpec_vpecnet.estimator import VpecNetEstimator
from vpecnet_synthetic import make_sequences

from vpec_skills.cli.main import main
from vpec_skills.data.sequence import SequenceReader
from vpec_skills.force_calibration import ForceCalibration


@pytest.mark.slow
def test_train_evaluate_estimate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = make_sequences(tmp_path / "data", n=2, frames=4)
    run = tmp_path / "run"
    assert main(["train", str(data), "--out", str(run), "--steps", "6", "--batch-size", "2",
                 "--input-size", "64x48", "--threads", "1", "--val-every", "0", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["steps"] == 6 and Path(summary["model"]).is_file()

    assert main(["evaluate", "--model", summary["model"], "--data", str(data), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert set(rows["tendon"]) >= {"temporal_accuracy", "contact_iou", "volumetric_iou",
                                   "mae_pa", "meets_paper"}
    assert main(["evaluate", "--model", summary["model"], "--data", str(data), "--json",
                 "--by-force"]) == 0
    by = json.loads(capsys.readouterr().out)["tendon"]
    assert by["temporal_accuracy"] == rows["tendon"]["temporal_accuracy"]
    assert sum(r["frames"] for r in by["by_force"]) == by["frames"]
    assert main(["evaluate", "--model", summary["model"], "--data", str(data), "--by-force"]) == 0
    assert "true force (N)" in capsys.readouterr().out

    data2 = make_sequences(tmp_path / "data2", n=2, frames=4, seed=7)
    assert main(["evaluate", "--model", summary["model"], "--data", str(data), "--data",
                 str(data2), "--per-data", "--json"]) == 0
    per = json.loads(capsys.readouterr().out)
    parts = [per[f"tendon [{d}]"] for d in (data, data2)]
    mean = per["tendon (mean of 2)"]
    for m in ("temporal_accuracy", "contact_iou", "volumetric_iou", "mae_pa"):
        assert mean[m] == pytest.approx(np.mean([r[m] for r in parts]))
    assert parts[0]["contact_iou"] == pytest.approx(rows["tendon"]["contact_iou"])
    assert mean["frames"] == per["tendon"]["frames"] == sum(r["frames"] for r in parts)
    assert mean["meets_paper"]["contact_iou"] == (mean["contact_iou"] >= 0.738)

    other = tmp_path / "other.pt"
    shutil.copy(summary["model"], other)
    assert main(["evaluate", "--model", summary["model"], "--model", str(other),
                 "--data", str(data)]) == 0
    table = capsys.readouterr().out
    assert "tendon (other.pt)" in table and table.count("paper") == 2

    seq = data / "seq0"
    r = SequenceReader(seq)
    img = tmp_path / "frame.png"
    cv2.imwrite(str(img), r.image(0, 0)[..., ::-1])
    out = tmp_path / "est"
    assert main(["estimate", str(img), "--calibration", str(seq), "--model", summary["model"],
                 "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["gripper"] == "tendon" and len(doc["frames"]) == 1
    assert doc["frames"][0]["force_n"] >= 0
    assert (out / "overlay_00000.png").is_file() and (out / "estimate.json").is_file()
    assert doc["decode"] == "argmax", "an untuned checkpoint decodes as VPEC does"

    assert main(["estimate", str(img), "--calibration", str(seq), "--model", summary["model"],
                 "--out", str(out), "--decode", "0.9", "--magnitude", "geometric",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["decode"] == \
        "P(contact) >= 0.9, geometric magnitude"
    for flag, bad in (("--decode", "often"), ("--magnitude", "loud")):
        assert main(["estimate", str(img), "--calibration", str(seq), "--model",
                     summary["model"], "--out", str(out), flag, bad]) == 1
        assert bad in capsys.readouterr().err


def test_estimate_needs_a_calibration(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    img = tmp_path / "x.png"
    cv2.imwrite(str(img), np.full((48, 64, 3), 128, np.uint8))
    from vpec_vpecnet.checkpoint import save_model
    from vpec_vpecnet.model import build_light

    ck = save_model(tmp_path / "m.pt", build_light(), "tendon")
    assert main(["estimate", str(img), "--model", str(ck)]) == 1
    assert "--calibration" in capsys.readouterr().err


def test_fresh_frames_take_the_campaign_look(tmp_path: Path) -> None:
    """`vpec evaluate --surface table --approach-m ...` generates its fresh frames that way."""
    import argparse

    from vpec_sim.campaign import look_kwargs
    from vpec_vpecnet.cli import EvaluateCommand
    from vpec_vpecnet.heldout import fresh_heldout

    parser = argparse.ArgumentParser()
    EvaluateCommand().add_arguments(parser)
    args = parser.parse_args(["--surface", "table", "--approach-m", "0.03", "0.05"])
    look = look_kwargs(args)
    assert look == {"approach_m": (0.03, 0.05), "hover_m": (0.002, 0.012), "surface": "table",
                    "poses": "rig", "imaging": "off", "cues": "contact"}
    root = fresh_heldout("tendon", tmp_path / "fresh", 1, 3, 90_001, **look)
    (seq,) = root.glob("tendon/*")
    assert seq.name.endswith("_table")
    assert SequenceReader(seq).extra["surface"] == "table"
    default = look_kwargs(parser.parse_args([]))
    assert default["surface"] == "pad", "no flags: the frames CI has always used"


@pytest.mark.parametrize(
    ("flags", "named"),
    [(["--surface", "table"], "--surface"), (["--seed", "5"], "--seed"),
     (["--approach-m", "0.03", "0.05", "--sequences", "2"], "--sequences, --approach-m"),
     (["--views", "unseen"], "--views unseen"), (["--imaging", "usb"], "--imaging")],
)
def test_evaluate_refuses_fresh_frame_flags_with_data(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], flags: list[str], named: str
) -> None:
    """Flags that only shape fresh frames are refused beside --data instead of ignored."""
    assert main(["evaluate", "--model", "tendon", "--data", str(tmp_path), *flags]) == 1
    err = capsys.readouterr().err
    assert named in err and "--data" in err


def test_per_data_needs_several_campaigns(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--per-data with one campaign has nothing to average and is refused, naming the flag."""
    assert main(["evaluate", "--model", "tendon", "--data", str(tmp_path), "--per-data"]) == 1
    assert "--per-data needs two or more --data" in capsys.readouterr().err


def test_tune_decode_writes_a_checkpoint_evaluate_uses(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from typing import Any

    import torch
    from vpec_vpecnet.checkpoint import read_checkpoint, save_model
    from vpec_vpecnet.model import build_light

    data = make_sequences(tmp_path / "data", n=2, frames=3)
    torch.manual_seed(0)
    net = build_light(input_size=(64, 48))
    head: Any = net.segmentation_head
    with torch.no_grad():
        head[0].bias.copy_(torch.tensor([0.5, 0, 0, 0, 1.0, 0, 0, 0, 0]))
    src = save_model(tmp_path / "m.pt", net, "tendon")
    out = tmp_path / "tuned.pt"
    assert main(["evaluate", "--model", str(src), "--data", str(data), "--tune-decode",
                 str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["scan"]) >= {"argmax", "P(contact) >= 0.9",
                                "argmax, geometric magnitude"} and doc["out"] == str(out)
    ck = read_checkpoint(out)
    assert ck["decode"]["contact_probability"] == doc["contact_probability"]
    assert ck["decode"]["magnitude"] == doc["magnitude"] in ("class", "geometric")
    assert ck["decode"]["frame_probability"] == doc["frame_probability"]
    from vpec_vpecnet.dataset import split_sequences

    assert ck["decode"]["sequences"] == len(split_sequences(data, "test", "tendon"))
    assert ck["decode"]["data"] == [str(data)]
    n = doc["frames_available"]
    assert ck["decode"]["frames"] == doc["frames"] == ck["decode"]["frames_available"] == n >= 2
    assert main(["evaluate", "--model", str(src), "--data", str(data), "--tune-decode",
                 str(tmp_path / "few.pt"), "--frames", str(n - 1)]) == 0
    assert f"on {n - 1} of {n} test frames (--frames {n - 1} caps it)" in capsys.readouterr().out
    assert main(["evaluate", "--model", str(out), "--data", str(data), "--json"]) == 0
    row = json.loads(capsys.readouterr().out)["tendon"]
    assert row["decode"] == doc["decode"]
    chosen = doc["scan"][doc["decode"]]
    assert row["contact_iou"] == pytest.approx(chosen["contact_iou"])
    assert row["volumetric_iou"] == pytest.approx(chosen["volumetric_iou"])
    assert main(["evaluate", "--model", str(out), "--data", str(data), "--magnitude",
                 "geometric", "--decode", "argmax", "--frame-gate", "none", "--json"]) == 0
    geo = json.loads(capsys.readouterr().out)["tendon"]
    assert geo["decode"] == "argmax, geometric magnitude"
    assert geo["volumetric_iou"] == pytest.approx(
        doc["scan"]["argmax, geometric magnitude"]["volumetric_iou"])

    flip = tmp_path / "flip.pt"
    assert main(["evaluate", "--model", str(src), "--data", str(data), "--tta", "flip",
                 "--tune-decode", str(flip), "--json"]) == 0
    fdoc = json.loads(capsys.readouterr().out)
    assert fdoc["decode"].endswith(", flip-averaged")
    assert read_checkpoint(flip)["decode"]["tta"] == "flip" and ck["decode"]["tta"] == "none"
    assert main(["evaluate", "--model", str(flip), "--data", str(data), "--json"]) == 0
    frow = json.loads(capsys.readouterr().out)["tendon"]
    assert frow["decode"] == fdoc["decode"], "auto: evaluated as it was tuned, flipped"
    assert frow["contact_iou"] == pytest.approx(fdoc["metrics"]["contact_iou"])
    assert main(["evaluate", "--model", str(flip), "--data", str(data), "--tta", "none",
                 "--json"]) == 0
    assert "flip" not in json.loads(capsys.readouterr().out)["tendon"]["decode"]
    assert main(["evaluate", "--model", str(src), "--data", str(data), "--tta", "rot"]) == 1
    assert "tta must be" in capsys.readouterr().err

    assert main(["evaluate", "--model", str(src), "--tune-decode", str(out)]) == 1
    assert "--data" in capsys.readouterr().err
    assert main(["evaluate", "--model", str(src), "--data", str(data), "--tune-decode",
                 str(out), "--seed", "5"]) == 1
    assert "--seed" in capsys.readouterr().err


def test_export_onnx_writes_the_bundled_model(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("onnx")
    pytest.importorskip("onnxruntime")
    out = tmp_path / "tendon.onnx"
    assert main(["export", "onnx", "--model", "tendon", "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["gripper"] == "tendon" and doc["input_size"] == [240, 192]
    assert doc["max_abs_logit_difference"] < 1e-2
    est = VpecNetEstimator(str(out))
    assert est.decoding == VpecNetEstimator("tendon", backend="torch").decoding == doc["decoding"]


def test_export_onnx_keeps_a_force_calibration(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("onnx")
    pytest.importorskip("onnxruntime")
    cal = ForceCalibration((0.0, 2.0, 6.0), (0.0, 1.0, 4.0), (1.0, 4.0), (0.3, 0.6))
    side = VpecNetEstimator("tendon", backend="torch").save_force_calibration(
        cal, tmp_path / "cal.json")
    out = tmp_path / "m.onnx"
    assert main(["export", "onnx", "--model", "tendon", "--force-calibration", str(side),
                 "--out", str(out)]) == 0
    assert "force calibration kept" in capsys.readouterr().out
    assert VpecNetEstimator(str(out)).force_calibration == cal


def test_export_onnx_refuses_another_suffix(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["export", "onnx", "--out", str(tmp_path / "m.pt")]) == 1
    assert ".onnx" in capsys.readouterr().err


def test_export_int8_needs_calibration_frames(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = str(tmp_path / "m.onnx")
    assert main(["export", "onnx", "--int8", "--out", out]) == 1
    assert "--calibration" in capsys.readouterr().err
    assert main(["export", "onnx", "--full-range", "--out", out]) == 1
    assert "only apply with --int8" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["export", "onnx", "--int8", "--calibration", str(empty), "--out", out]) == 1
    assert "no tendon train sequences" in capsys.readouterr().err


def test_export_int8_then_evaluate_it_beside_the_float_model(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The int8 file carries its precision, loads as a model, and ``vpec evaluate`` runs it
    through the same metrics as the checkpoint it came from, on the same frames."""
    pytest.importorskip("onnx")
    pytest.importorskip("onnxruntime")
    data = make_sequences(tmp_path / "data", n=2, frames=3)
    out = tmp_path / "int8.onnx"
    assert main(["export", "onnx", "--model", "tendon", "--int8", "--calibration", str(data),
                 "--calibration-frames", "4", "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["precision"] == "int8" and doc["calibration_frames"] == 4
    assert 0.9 <= doc["class_agreement"] <= 1.0
    assert VpecNetEstimator(str(out)).precision == "int8"
    assert main(["evaluate", "--model", "tendon", "--model", str(out), "--data", str(data),
                 "--device", "cpu", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows["tendon"]["frames"] == rows["tendon (int8.onnx)"]["frames"] > 0
    assert rows["tendon (int8.onnx)"]["decode"] == rows["tendon"]["decode"]


def test_views_unseen_draws_the_reserved_views_and_looks_with_imaging() -> None:
    """`--views unseen` sets the source's poses, surface and imaging itself, and refuses one of
    those flags beside it rather than quietly mixing the two."""
    import argparse

    from vpec_vpecnet.cli import EvaluateCommand
    from vpec_vpecnet.heldout import dataset_source

    parser = argparse.ArgumentParser()
    EvaluateCommand().add_arguments(parser)
    src = dataset_source()
    look = src.view_options("unseen", parser.parse_args(["--views", "unseen"]))
    assert (look["poses"], look["surface"], look["imaging"]) == ("unseen", "unseen", "mixed")
    assert src.view_options("rig", parser.parse_args([])) == src.options(parser.parse_args([]))
    from vpec_skills.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match="--surface"):
        src.view_options("unseen", parser.parse_args(["--views", "unseen", "--surface", "pad"]))


def test_loo_marks_the_cameras_a_model_was_not_trained_on(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`--views loo` gives a row per camera beside the pooled one, each saying whether the
    checkpoint's ``train_cameras`` held it; one camera on its own is the pooled figure."""
    from vpec_vpecnet.checkpoint import save_model
    from vpec_vpecnet.model import build_light

    data = make_sequences(tmp_path / "data", n=2, frames=1)
    for trained, tag in ((None, "seen in training"), ([1, 2, 3], "left out")):
        ck = save_model(tmp_path / "m.pt", build_light(input_size=(64, 48)), "tendon",
                        train_cameras=trained)
        assert main(["evaluate", "--model", str(ck), "--data", str(data), "--views", "loo",
                     "--json"]) == 0
        rows = json.loads(capsys.readouterr().out)
        row = rows[f"tendon [cam0, {tag}]"]
        assert row["left_out"] == (trained is not None) and row["camera"] == 0
        assert row["contact_iou"] == rows["tendon"]["contact_iou"]
