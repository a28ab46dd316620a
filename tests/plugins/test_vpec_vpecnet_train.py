"""Training: a short run on tiny synthetic sequences lowers the loss; resume; the LR schedule."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
import torch
from vpec_vpecnet.estimator import VpecNetEstimator
from vpec_vpecnet.model import FPN
from vpec_vpecnet.train import TrainConfig, lr_at, train, val_score
from vpecnet_synthetic import make_sequences

from vpec_skills.errors import CheckpointError


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_sequences(tmp_path_factory.mktemp("seqs"))


def _net(est: VpecNetEstimator) -> FPN:
    """The estimator's torch network (None only where it runs an ONNX export)."""
    assert est.net is not None
    return est.net


def _cfg(data: Path, out: Path, steps: int, **kw: object) -> TrainConfig:
    kw.setdefault("val_every", 0)
    kw.setdefault("input_size", (64, 48))
    return TrainConfig(data=[str(data)], out=str(out), steps=steps, batch_size=4,
                       val_frames=8, ckpt_every=5,
                       threads=1, show_progress=False, **kw)  # type: ignore[arg-type]


def test_short_training_lowers_the_loss(data: Path, tmp_path: Path) -> None:
    torch.manual_seed(0)
    s = train(_cfg(data, tmp_path / "run", 40))
    assert s["steps"] == 40 and s["gripper"] == "tendon"
    assert s["final_loss"] < 0.6 * s["first_loss"]
    assert s["val"] is not None and 0 <= s["val"]["contact_iou"] <= 1
    est = VpecNetEstimator(s["model"])
    assert est.input_size == (64, 48) and est.gripper == "tendon"
    log = [json.loads(line) for line in (tmp_path / "run" / "log.jsonl").read_text().split("\n")
           if line]
    assert any("loss" in e for e in log) and any("val" in e for e in log)


def test_resume_continues_from_the_last_step(data: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    train(_cfg(data, out, 5, augment=False))
    state = torch.load(out / "last.pt", weights_only=True)
    assert state["step"] == 5
    s = train(_cfg(data, out, 8, augment=False, resume=True))
    assert s["steps"] == 8
    assert torch.load(out / "last.pt", weights_only=True)["step"] == 8


def test_init_warm_starts_from_a_checkpoint(data: Path, tmp_path: Path) -> None:
    torch.manual_seed(0)
    first = train(_cfg(data, tmp_path / "a", 40))
    warm = train(_cfg(data, tmp_path / "b", 3, init=first["model"]))
    assert warm["first_loss"] < 0.7 * first["first_loss"]
    with pytest.raises(CheckpointError, match="cannot start from"):
        train(TrainConfig(data=[str(data)], out=str(tmp_path / "c"), steps=1, batch_size=2,
                          variant="full", val_every=0, show_progress=False,
                          init=first["model"]))


def test_init_carries_the_weights_to_another_input_size(data: Path, tmp_path: Path) -> None:
    torch.manual_seed(0)
    first = train(_cfg(data, tmp_path / "a", 40))
    big = train(_cfg(data, tmp_path / "b", 0, init=first["model"], input_size=(96, 80)))
    src, dst = VpecNetEstimator(first["model"]), VpecNetEstimator(big["model"])
    assert dst.input_size == (96, 80) and src.input_size == (64, 48)
    for (k, v), (k2, v2) in zip(_net(src).state_dict().items(), _net(dst).state_dict().items(),
                                strict=True):
        assert k == k2 and torch.allclose(v.float(), v2.float(), atol=1e-3), k


def test_init_grows_the_fine_block_from_a_first_layout_model(data: Path, tmp_path: Path) -> None:
    """A bundled model of the 1/4-resolution layout may start a run of the fine-block layout,
    not the other way round."""
    torch.manual_seed(0)
    old = train(_cfg(data, tmp_path / "a", 30, fine_channels=0))
    est = VpecNetEstimator(old["model"])
    assert _net(est).fine is None
    warm = train(_cfg(data, tmp_path / "b", 2, init=old["model"]))
    assert warm["first_loss"] < 0.8 * old["first_loss"]
    assert _net(VpecNetEstimator(warm["model"])).fine is not None
    with pytest.raises(CheckpointError, match="cannot start from"):
        train(_cfg(data, tmp_path / "c", 1, init=warm["model"], fine_channels=0))


def test_best_validation_is_kept_as_a_deployable_model(data: Path, tmp_path: Path) -> None:
    torch.manual_seed(0)
    out = tmp_path / "run"
    s = train(_cfg(data, out, 12, val_every=4))
    vals = [e for e in _log(out) if "val" in e]
    assert [e["step"] for e in vals] == [4, 8, 12]
    top = max(vals, key=lambda e: val_score(e["val"]))
    assert s["best"]["step"] == top["step"] and s["best"]["val"] == top["val"]
    saved = torch.load(out / "best.pt", weights_only=True)
    assert saved["step"] == top["step"] and saved["val"] == top["val"]
    assert VpecNetEstimator(out / "best.pt").gripper == "tendon"
    s2 = train(_cfg(data, out, 16, val_every=4, resume=True))
    vals = [e for e in _log(out) if "val" in e]
    assert s2["best"]["step"] == max(vals, key=lambda e: val_score(e["val"]))["step"], (
        "resume ranks against the earlier validations"
    )
    assert torch.load(out / "best.pt", weights_only=True)["step"] == s2["best"]["step"]


def _log(out: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (out / "log.jsonl").read_text().split("\n") if line]


def test_val_score_is_the_mean_of_table_i_metrics() -> None:
    r = {"temporal_accuracy": 0.9, "contact_iou": 0.6, "volumetric_iou": 0.3, "mae_pa": 5.0}
    assert val_score(r) == pytest.approx(0.6)


def test_learning_rate_drops_after_a_sixth() -> None:
    cfg = TrainConfig(data=[], out="", steps=600)
    assert lr_at(0, cfg) == 1e-3 and lr_at(99, cfg) == 1e-3
    assert lr_at(100, cfg) == pytest.approx(1e-4) and lr_at(599, cfg) == pytest.approx(1e-4)


def test_patches_are_windows_of_the_crop_centred_on_contact(data: Path) -> None:
    from vpec_vpecnet.dataset import Augment, PressureCrops, split_sequences

    seqs = split_sequences(data, "train")
    ds = PressureCrops(seqs, (64, 48), "tendon", Augment(), patch=(32, 16), patch_contact=1.0)
    x, y = ds[0]
    assert tuple(x.shape) == (3, 16, 32) and tuple(y.shape) == (16, 32)
    pressed = [i for i in range(len(ds)) if ds.readers[ds.items[i][0]].pressure_kpa(
        ds.items[i][1]).max() > 0]
    hits = sum(ds.sample(i)[1].max() > 1000 for i in pressed)
    assert hits >= 0.8 * len(pressed)


def test_windows_of_frames_without_contact_find_the_recorded_fingertips(tmp_path: Path) -> None:
    import numpy as np
    from vpec_vpecnet.dataset import Augment, PressureCrops
    from vpecnet_synthetic import H, W, _cal

    from vpec_skills.data.sequence import SequenceWriter
    from vpec_skills.types import apply_homography

    cal = _cal()
    rng = np.random.default_rng(3)
    for name, record_tips in (("tips", True), ("none", False)):
        with SequenceWriter(tmp_path / name, [cal], "tendon") as w:
            for t in range(12):
                tip = np.array([rng.uniform(0.03, 0.2), rng.uniform(0.02, 0.11), 0.004])
                u, v = apply_homography(cal.homography, tip[None, :2])[0]
                img = np.full((H, W, 3), 200, np.uint8)
                yy, xx = np.mgrid[:H, :W]
                img[(xx - u) ** 2 + (yy - v) ** 2 < 9] = (20, 20, 20)
                info = {"tips_m": [tip.tolist()]} if record_tips else {}
                w.add([img], np.zeros((105, 185)), 0.1 * t, info=info)

    def dark_windows(name: str) -> int:
        ds = PressureCrops([tmp_path / name], (64, 48), "tendon", Augment(rotation_deg=0),
                           patch=(16, 12), patch_contact=1.0)
        return sum(int(ds.sample(i)[0].min() < 100) for i in range(len(ds)))

    assert dark_windows("tips") >= 10
    assert dark_windows("none") < dark_windows("tips")


def test_magnitude_loss_counts_classes_off_on_pressed_pixels_only() -> None:
    from vpec_vpecnet.train import magnitude_loss

    log2v = torch.log2(torch.tensor([1.0, 750, 1500, 3000, 6000, 12000, 24000, 48000, 80000]))
    target = torch.tensor([[[0, 3]]])
    sure = torch.full((1, 9, 1, 2), -30.0)
    sure[0, 3, 0, 1] = 30.0
    sure[0, 0, 0, 0] = 30.0
    assert float(magnitude_loss(sure, target, log2v)) == pytest.approx(0.0, abs=1e-6)
    two_off = sure.clone()
    two_off[0, 3, 0, 1], two_off[0, 5, 0, 1] = -30.0, 30.0
    assert float(magnitude_loss(two_off, target, log2v)) == pytest.approx(2.0, abs=1e-5)
    two_off[0, 5, 0, 0] = 99.0
    assert float(magnitude_loss(two_off, target, log2v)) == pytest.approx(2.0, abs=1e-5)
    none = torch.zeros((1, 9, 1, 2), requires_grad=True)
    loss = magnitude_loss(none, torch.zeros((1, 1, 2), dtype=torch.long), log2v)
    torch.autograd.backward(loss)  # loss.backward(), which torch leaves unannotated
    assert float(loss.detach()) == 0.0 and none.grad is not None


def test_training_with_the_magnitude_loss_lowers_the_loss(data: Path, tmp_path: Path) -> None:
    res = train(_cfg(data, tmp_path / "run", 40, magnitude_weight=0.5, nonzero_weight=2.0))
    assert res["final_loss"] < res["first_loss"]
    with pytest.raises(Exception, match="magnitude_weight"):
        train(_cfg(data, tmp_path / "bad", 2, magnitude_weight=-1.0))


def test_frame_loss_asks_each_frame_about_its_surest_pixel() -> None:
    from vpec_vpecnet.train import frame_loss

    target = torch.zeros((2, 1, 3), dtype=torch.long)
    target[0, 0, 2] = 4
    logits = torch.zeros((2, 9, 1, 3))
    logits[:, 0] = 30.0
    logits[0, 0, 0, 2], logits[0, 4, 0, 2] = -30.0, 30.0
    assert float(frame_loss(logits, target)) == pytest.approx(0.0, abs=1e-6)
    phantom = logits.clone()
    phantom[1, 0, 0, 1], phantom[1, 5, 0, 1] = -30.0, 30.0
    assert float(frame_loss(phantom, target)) == pytest.approx(30.0, abs=1e-3)
    misplaced = logits.clone()
    misplaced[0, 0, 0, 2], misplaced[0, 4, 0, 2] = 30.0, -30.0
    misplaced[0, 0, 0, 0], misplaced[0, 4, 0, 0] = -30.0, 30.0
    assert float(frame_loss(misplaced, target)) == pytest.approx((30.0 - math.log(7)) / 2, abs=1e-3)
    unsure = torch.zeros((1, 9, 1, 3), requires_grad=True)
    loss = frame_loss(unsure, target[:1])
    torch.autograd.backward(loss)  # loss.backward(), which torch leaves unannotated
    assert float(loss.detach()) == pytest.approx(-math.log(8 / 9), abs=1e-5)
    assert unsure.grad is not None and float(unsure.grad[0, 0, 0, 2]) > 0
    assert float(unsure.grad[0, :, 0, :2].abs().sum()) == 0.0


def test_training_with_the_frame_loss_lowers_the_loss(data: Path, tmp_path: Path) -> None:
    res = train(_cfg(data, tmp_path / "run", 40, frame_weight=0.5, nonzero_weight=2.0))
    assert res["final_loss"] < res["first_loss"]
    lines = (tmp_path / "run" / "log.jsonl").read_text().splitlines()
    logged = [json.loads(line) for line in lines]
    steps = [e for e in logged if "loss" in e]
    assert steps and all("frame_loss" in e for e in steps)
    with pytest.raises(Exception, match="frame_weight"):
        train(_cfg(data, tmp_path / "bad", 2, frame_weight=float("nan")))


def test_force_loss_is_the_relative_error_of_the_integrated_force() -> None:
    from vpec_vpecnet.train import FORCE_LOSS_FLOOR_N, force_loss

    values = torch.tensor([0.0, 750, 1500, 3000, 6000, 12000, 24000, 48000, 80000])
    area = torch.full((2, 1, 2), 1e-4)
    sure = torch.full((2, 9, 1, 2), -30.0)
    sure[:, 0] = 30.0
    sure[0, 0, 0, 1], sure[0, 4, 0, 1] = -30.0, 30.0
    truth = torch.tensor([0.6, 0.0])
    assert float(force_loss(sure, area, truth, values)) == pytest.approx(0.0, abs=1e-6)
    phantom = sure.clone()
    phantom[1, 0, 0, 0], phantom[1, 3, 0, 0] = -30.0, 30.0
    assert float(force_loss(phantom, area, truth, values)) == pytest.approx(
        0.3 / FORCE_LOSS_FLOOR_N / 2, abs=1e-5)
    unsure = torch.zeros((1, 9, 1, 2), requires_grad=True)
    loss = force_loss(unsure, area[:1], torch.tensor([5.0]), values)
    torch.autograd.backward(loss)  # loss.backward(), which torch leaves unannotated
    assert unsure.grad is not None and float(unsure.grad[0, 8].sum()) < 0, \
        "a map reading too little force is pushed toward the high classes"


def test_crops_with_forces_integrate_to_the_sensor_force(data: Path) -> None:
    from vpec_vpecnet.dataset import Augment, PressureCrops, split_sequences

    seqs = split_sequences(data, "train", "tendon")
    plain = PressureCrops(seqs, (240, 192), "tendon")
    assert len(plain[0]) == 2
    ds = PressureCrops(seqs, (240, 192), "tendon", forces=True)
    aug = PressureCrops(seqs, (240, 192), "tendon", Augment(), seed=3, forces=True)
    pressed = [i for i in range(len(ds)) if ds.sensor_force(i) > 0.2][:4]
    assert pressed
    for i in pressed:
        _, y, area, force = ds[i]
        assert area.shape == y.shape and float(area.min()) > 0
        assert float(force) == pytest.approx(ds.sensor_force(i), rel=0.01)
        _, y2, area2, force2 = aug[i]
        assert area2.shape == y2.shape and 0 <= float(force2) <= 1.05 * ds.sensor_force(i)


def test_training_with_the_force_loss_lowers_the_loss(data: Path, tmp_path: Path) -> None:
    res = train(_cfg(data, tmp_path / "run", 40, force_weight=0.5, nonzero_weight=2.0))
    assert res["final_loss"] < res["first_loss"]
    logged = [json.loads(line) for line in (tmp_path / "run" / "log.jsonl").read_text()
              .splitlines()]
    steps = [e for e in logged if "loss" in e]
    assert steps and all("force_loss" in e for e in steps)
    with pytest.raises(Exception, match="force_weight"):
        train(_cfg(data, tmp_path / "bad", 2, force_weight=-0.1))


def test_validation_decodes_with_the_chosen_magnitude(data: Path, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    import vpec_vpecnet.train as train_mod
    from vpec_vpecnet.evaluate import evaluate_model

    seen: list[str] = []
    real = evaluate_model

    def spy(*args: object, **kw: object) -> dict[str, float]:
        seen.append(str(kw.get("magnitude")))
        return real(*args, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(train_mod, "evaluate_model", spy)
    s = train(_cfg(data, tmp_path / "run", 4, val_every=2, val_magnitude="geometric"))
    assert seen and set(seen) == {"geometric"} and s["best"] is not None
    with pytest.raises(Exception, match="val_magnitude"):
        train(_cfg(data, tmp_path / "bad", 2, val_magnitude="loud"))


def test_hard_items_are_light_contacts_and_hovers_near_the_surface(tmp_path: Path) -> None:
    import numpy as np
    from vpec_vpecnet.dataset import PressureCrops
    from vpecnet_synthetic import H, W, _cal

    from vpec_skills.data.sequence import SequenceWriter
    from vpec_skills.types import FloatArray

    light = np.zeros((105, 185))
    light[50:53, 90:93] = 10.0
    hard = np.zeros((105, 185))
    hard[40:64, 80:104] = 40.0
    frames: list[tuple[dict[str, Any], FloatArray, bool]] = [
        ({"force_n": 0.5}, light, True),
        ({"force_n": 2.0}, hard, False),
        ({"force_n": 0.0, "tips_m": [[0.1, 0.05, 0.002]]}, np.zeros((105, 185)), True),
        ({"force_n": 0.0, "tips_m": [[0.1, 0.05, 0.02]]}, np.zeros((105, 185)), False),
        ({"force_n": 0.0}, np.zeros((105, 185)), False),
        ({}, light, True),
        ({}, hard, False),
    ]
    with SequenceWriter(tmp_path / "s", [_cal(), _cal()], "tendon") as w:
        for t, (info, p, _) in enumerate(frames):
            w.add([np.full((H, W, 3), 200, np.uint8)] * 2, p, 0.1 * t, info=info)
    ds = PressureCrops([tmp_path / "s"], (64, 48), "tendon")
    flags = ds.hard_items()
    assert flags.tolist() == [want for *_, want in frames for _ in range(2)]
    assert not ds.hard_items(light_force_n=0.1, hover_m=0.001).any()


def test_weighted_batches_draw_items_in_proportion_to_their_weight() -> None:
    import numpy as np
    from vpec_vpecnet.train import RandomBatches

    from vpec_skills.errors import InvalidInputError

    w = np.ones(10)
    w[0] = 9.0
    drawn = np.concatenate(list(RandomBatches(10, 50, 40, seed=1, weights=w)))
    assert abs(float((drawn == 0).mean()) - 0.5) < 0.05
    uniform = np.concatenate(list(RandomBatches(10, 50, 40, seed=1)))
    assert abs(float((uniform == 0).mean()) - 0.1) < 0.03
    again = list(RandomBatches(10, 50, 40, seed=1, weights=w, start=30))
    assert again == list(RandomBatches(10, 50, 40, seed=1, weights=w))[30:]
    for bad in (np.zeros(10), -w, w[:5], np.full(10, np.nan)):
        with pytest.raises(InvalidInputError, match="batch weights"):
            RandomBatches(10, 4, 2, seed=0, weights=bad)


def test_training_with_hard_frames_weighted_runs_and_refuses_weights_below_1(
        data: Path, tmp_path: Path) -> None:
    res = train(_cfg(data, tmp_path / "run", 6, hard_weight=4.0))
    assert res["steps"] == 6
    state = torch.load(tmp_path / "run" / "last.pt", weights_only=True)
    assert state["train_config"]["hard_weight"] == 4.0
    with pytest.raises(Exception, match="hard_weight"):
        train(_cfg(data, tmp_path / "bad", 2, hard_weight=0.5))
