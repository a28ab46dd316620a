"""The vpecnet estimator: checkpoints (ours and VPEC's bare state dicts), errors, estimates."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import torch
from vpec_vpecnet.checkpoint import save_model
from vpec_vpecnet.estimator import VpecNetEstimator
from vpec_vpecnet.model import FPN, build_light

from vpec_skills.errors import CheckpointError, InvalidInputError
from vpec_skills.types import Frame, PressureImage

torch.set_num_threads(1)
W, H = 320, 256


def _frame(t: float = 0.0, homography: bool = True) -> Frame:
    K = np.array([[260.0, 0, W / 2], [0, 260.0, H / 2], [0, 0, 1]])
    R = cv2.Rodrigues(np.array([np.pi + 0.4, 0.0, 0.0]))[0]
    cam = np.array([0.115, 0.065 + 0.4 * np.sin(0.4), 0.4 * np.cos(0.4)])
    Hm = K @ np.column_stack([R[:, 0], R[:, 1], -R @ cam])
    img = np.random.default_rng(0).integers(0, 255, (H, W, 3), dtype=np.uint8)
    return Frame(img, t, camera="cam0", homography=Hm / Hm[2, 2] if homography else None)


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory: pytest.TempPathFactory) -> Path:
    torch.manual_seed(0)
    m = build_light()
    head: Any = m.segmentation_head
    with torch.no_grad():
        head[0].bias.copy_(torch.tensor([0, 0, 0, 0, 0, 0, 5.0, 0, 0]))
    return save_model(tmp_path_factory.mktemp("ck") / "m.pt", m, "tendon", half=True)


def test_estimates_a_frame_aligned_pressure_image(ckpt: Path) -> None:
    est = VpecNetEstimator(str(ckpt), device="cpu")
    assert est.gripper == "tendon" and est.variant == "light"
    with est:
        pimg = est.estimate(_frame(2.0))
    assert isinstance(pimg, PressureImage)
    assert pimg.pressure.shape == (H, W) and pimg.timestamp == 2.0 and pimg.camera == "cam0"
    # class 6 everywhere in the crop -> 24 kPa inside, 0 outside the crop
    assert pimg.pressure.max() == pytest.approx(24000.0)
    assert pimg.pressure[0, 0] == 0.0 or pimg.pressure.min() == 0.0
    assert pimg.force > 0


def test_batch_equals_single(ckpt: Path) -> None:
    est = VpecNetEstimator(str(ckpt), batch_size=2)
    frames = [_frame(0.0), _frame(0.1), _frame(0.2)]
    batch = est.estimate_batch(frames)
    assert [p.timestamp for p in batch] == [0.0, 0.1, 0.2]
    assert np.allclose(batch[1].pressure, est.estimate(frames[1]).pressure)


def _class6_everywhere() -> Any:
    """A light model whose head says class 6 (24 kPa) everywhere, P(any pressure) = 0.964."""
    m = build_light()
    head: Any = m.segmentation_head
    with torch.no_grad():
        head[0].weight.zero_()
        head[0].bias.copy_(torch.tensor([0, 0, 0, 0, 0, 0, 3.0, 0, 0]))
    return m


def test_decodes_with_the_checkpoints_tuned_threshold(tmp_path: Path, ckpt: Path) -> None:
    """A head that says class 6 with P(any pressure) = 0.964 everywhere: a tuned 0.97 reads no
    contact, the argmax (asked for, or with no tuned value) and 0.9 read 24 kPa."""
    m = _class6_everywhere()
    tuned = save_model(tmp_path / "tuned.pt", m, "tendon", decode={"contact_probability": 0.97})
    est = VpecNetEstimator(str(tuned))
    assert est.decode == pytest.approx(0.97) and est.decoding == "P(contact) >= 0.97"
    assert est.estimate(_frame()).pressure.max() == 0.0
    assert VpecNetEstimator(str(tuned), decode="argmax").estimate(_frame()).pressure.max() == \
        pytest.approx(24000.0)
    assert VpecNetEstimator(str(tuned), decode=0.9).estimate(_frame()).pressure.max() == \
        pytest.approx(24000.0)
    assert VpecNetEstimator(str(ckpt)).decode is None, "no tuned value: VPEC's argmax"
    with pytest.raises(InvalidInputError, match="contact probability"):
        VpecNetEstimator(str(ckpt), decode="sometimes")


def test_reads_the_checkpoints_tuned_magnitude(tmp_path: Path) -> None:
    """The same head (74 % of the pressure mass on class 6, 24 kPa): the tuned geometric
    magnitude reads below 24 kPa, "class" reads 24 kPa; a bad option is refused by name."""
    m = _class6_everywhere()
    tuned = save_model(tmp_path / "geo.pt", m, "tendon",
                       decode={"contact_probability": 0.9, "magnitude": "geometric"})
    est = VpecNetEstimator(str(tuned))
    assert est.magnitude == "geometric" and est.decoding.endswith("geometric magnitude")
    assert 6000.0 < est.estimate(_frame()).pressure.max() < 24000.0
    flat = VpecNetEstimator(str(tuned), magnitude="class")
    assert flat.estimate(_frame()).pressure.max() == pytest.approx(24000.0)
    with pytest.raises(InvalidInputError, match="magnitude must be"):
        VpecNetEstimator(str(tuned), magnitude="loud")


def test_reads_the_checkpoints_tuned_frame_gate(tmp_path: Path) -> None:
    """The same head (P(any pressure) = 0.964 everywhere): a tuned 0.9 pixel threshold reads
    24 kPa; with a tuned frame gate of 0.97 no pixel is sure enough and the frame reads empty;
    "none" turns the gate off; a bad option is refused by name."""
    m = _class6_everywhere()
    tuned = save_model(tmp_path / "gated.pt", m, "tendon",
                       decode={"contact_probability": 0.9, "frame_probability": 0.97})
    est = VpecNetEstimator(str(tuned))
    assert est.frame_gate == pytest.approx(0.97) and est.decoding.endswith("frame gate 0.97")
    assert est.estimate(_frame()).pressure.max() == 0.0
    assert VpecNetEstimator(str(tuned), frame_gate="none").estimate(_frame()).pressure.max() == \
        pytest.approx(24000.0)
    assert VpecNetEstimator(str(tuned), frame_gate=0.95).estimate(_frame()).pressure.max() == \
        pytest.approx(24000.0)
    with pytest.raises(InvalidInputError, match="frame gate"):
        VpecNetEstimator(str(tuned), frame_gate="often")


def _net(est: VpecNetEstimator) -> FPN:
    """The estimator's torch network (None only where it runs an ONNX export)."""
    assert est.net is not None
    return est.net


def test_reads_the_checkpoints_test_time_augmentation(tmp_path: Path) -> None:
    """A checkpoint tuned with tta "flip" averages each crop with its mirror ("auto"); "none"
    runs one view and reads differently on a lopsided network; a bad option is refused."""
    torch.manual_seed(3)
    m = build_light()
    tuned = save_model(tmp_path / "flip.pt", m, "tendon",
                       decode={"contact_probability": 0.5, "tta": "flip"})
    est = VpecNetEstimator(str(tuned))
    assert _net(est).flip_average and est.decoding == "P(contact) >= 0.5, flip-averaged"
    one = VpecNetEstimator(str(tuned), tta="none")
    assert not _net(one).flip_average and one.decoding == "P(contact) >= 0.5"
    x, _ = est._prepare(_frame())
    with torch.inference_mode():
        t = torch.from_numpy(x[None])
        single = _net(one)(t)
        mean = 0.5 * (single + _net(one)(t.flip(-1)).flip(-1))
        assert torch.allclose(_net(est)(t), mean, atol=1e-4)
        assert not torch.allclose(single, mean, atol=1e-3)
    assert _net(VpecNetEstimator(str(tuned), tta="flip")).flip_average
    plain = save_model(tmp_path / "plain.pt", m, "tendon")
    assert not _net(VpecNetEstimator(str(plain))).flip_average, "untuned: no augmentation"
    with pytest.raises(InvalidInputError, match="tta must be"):
        VpecNetEstimator(str(tuned), tta="rotate")


def test_frame_without_homography(ckpt: Path) -> None:
    with pytest.raises(InvalidInputError, match="no homography"):
        VpecNetEstimator(str(ckpt)).estimate(_frame(homography=False))


def test_checkpoint_errors(tmp_path: Path, ckpt: Path) -> None:
    with pytest.raises(CheckpointError, match="does not exist"):
        VpecNetEstimator(str(tmp_path / "nope.pt"))
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError, match="corrupt"):
        VpecNetEstimator(str(bad))
    sd = torch.load(ckpt, weights_only=True)["state_dict"]
    del sd["decoder.p5.weight"]
    torch.save(sd, tmp_path / "stretch_partial.pt")  # a bare state dict is taken as "full"
    with pytest.raises(CheckpointError, match="does not match the full"):
        VpecNetEstimator(str(tmp_path / "stretch_partial.pt"))
    with pytest.raises(InvalidInputError, match="unknown variant"):
        VpecNetEstimator("tendon", variant="medium")


def test_bare_full_state_dict_loads(tmp_path: Path) -> None:
    """VPEC's released checkpoints are bare state dicts of smp's FPN; the gripper comes from
    the file name (stretch -> tendon, soft -> pneumatic)."""
    from vpec_vpecnet.model import build_full

    torch.save(build_full().state_dict(), tmp_path / "soft_nopinch_59.pt")
    est = VpecNetEstimator(str(tmp_path / "soft_nopinch_59.pt"))
    assert (est.variant, est.gripper, est.input_size) == ("full", "pneumatic", (480, 384))


def test_untrained_model_for_benchmarks_keeps_the_interface() -> None:
    import numpy as np

    from vpec_skills.registry import load_estimator
    from vpec_skills.types import Frame

    est = load_estimator("vpecnet", model="untrained", variant="light")
    H = np.array([[1500.0, 0, 20], [0, 1500.0, 20], [0, 0, 1]])
    frame = Frame(np.zeros((96, 120, 3), np.uint8), 0.0, homography=H)
    out = est.estimate(frame)
    assert isinstance(est, VpecNetEstimator) and est.variant == "light"
    assert out.pressure.shape == (96, 120)


def test_force_calibration_travels_in_the_checkpoint_and_as_json(tmp_path: Path) -> None:
    import json

    from vpec_skills.force_calibration import ForceCalibration

    cal = ForceCalibration((0.0, 2.0, 6.0), (0.0, 1.0, 4.0), (1.0, 4.0), (0.3, 0.6))
    est = VpecNetEstimator(model="tendon", force_calibration="none")
    assert est.force_calibration is None
    out = est.save_force_calibration(cal, tmp_path / "tendon_cal.pt")
    assert VpecNetEstimator(model=str(out)).force_calibration == cal
    assert VpecNetEstimator(model=str(out), force_calibration="none").force_calibration is None
    side = est.save_force_calibration(cal, tmp_path / "cal.json")
    assert json.loads(side.read_text())["calibration"]["true"] == [0.0, 1.0, 4.0]
    assert VpecNetEstimator(model="tendon", force_calibration=str(side)).force_calibration == cal
    with pytest.raises(InvalidInputError, match="cannot read force calibration"):
        VpecNetEstimator(model="tendon", force_calibration=str(tmp_path / "missing.json"))


def test_the_bundled_tendon_model_carries_its_force_calibration() -> None:
    est = VpecNetEstimator(model="tendon")
    cal = est.force_calibration
    assert cal is not None and cal.frames > 1000
    assert cal.apply(4.56) == pytest.approx(3.0, abs=0.3)
