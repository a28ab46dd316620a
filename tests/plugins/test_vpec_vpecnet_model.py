"""VPEC-Net's architecture: smp-identical parameter names and shapes, forward shapes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from vpec_vpecnet.model import NUM_CLASSES, build_full, build_light, build_model

FIXTURE = Path(__file__).parent / "fixtures" / "smp_fpn_se_resnext50_32x4d_keys.json"

torch.set_num_threads(1)


def test_full_state_dict_matches_smp_exactly() -> None:
    """Keys, order and shapes of smp.FPN("se_resnext50_32x4d", classes=9) (pinned fixture)."""
    ref = json.loads(FIXTURE.read_text())
    ours = [[k, list(v.shape)] for k, v in build_full().state_dict().items()]
    assert ref["num_tensors"] == 413
    assert ours == ref["keys"]


def test_full_parameter_count() -> None:
    assert sum(p.numel() for p in build_full().parameters()) == 28_119_929


@pytest.mark.parametrize("variant", ["full", "light"])
def test_forward_shapes(variant: str) -> None:
    m = build_model(variant).eval()
    x = torch.randn(2, 3, 64, 96)
    with torch.inference_mode():
        y = m(x)
    assert y.shape == (2, NUM_CLASSES, 64, 96)
    assert torch.isfinite(y).all()


def test_light_is_small_and_has_its_input_size() -> None:
    m = build_light()
    assert sum(p.numel() for p in m.parameters()) < 2_000_000
    w, h = m.input_size
    assert w / h == pytest.approx(480 / 384)
    with torch.inference_mode():
        assert m.eval()(torch.zeros(1, 3, h, w)).shape == (1, NUM_CLASSES, h, w)


def test_bad_input_and_variant() -> None:
    with pytest.raises(ValueError, match="divisible by 32"):
        build_full()(torch.zeros(1, 3, 50, 64))
    with pytest.raises(ValueError, match="unknown VPEC-Net variant"):
        build_model("huge")


def test_fine_block_starts_as_the_first_layout() -> None:
    """A 1/4-resolution model's weights in a fine-block model give (nearly) its logits."""
    torch.manual_seed(0)
    old = build_light(fine_channels=0).eval()
    new = build_light()
    assert new.fine is not None and old.fine is None
    missing, unexpected = new.load_state_dict(old.state_dict(), strict=False)
    assert not unexpected and missing and all(k.startswith("fine.") for k in missing)
    new.eval()
    x = torch.randn(2, 3, 96, 128)
    with torch.inference_mode():
        a, b = old(x), new(x)
    assert (a.argmax(1) == b.argmax(1)).float().mean() > 0.99
    with torch.no_grad():
        new.fine.out.weight.normal_()  # type: ignore[union-attr]
    with torch.inference_mode():
        assert not torch.allclose(new(x), a, atol=1e-3)


def test_fine_block_works_at_the_encoders_stride_2_resolution() -> None:
    """The decoder's output is at 1/4 of the input; the fine block brings it to the stride-2
    features' 1/2 (the IoU this buys is measured by evaluate.resolution_bound)."""
    torch.manual_seed(0)
    m = build_light().eval()
    feats = m.encoder(torch.randn(1, 3, 96, 128))
    assert feats[1].shape[-2:] == (48, 64)
    d = m.decoder(feats)
    assert d.shape[-2:] == (24, 32)
    assert m.fine is not None and m.fine(d, feats[1]).shape[-2:] == (48, 64)


def test_flip_average_is_the_mean_of_the_image_and_its_mirror() -> None:
    """In eval mode flip_average averages the logits of x and of its mirror (mirrored back);
    training ignores it, and the weights are the same either way."""
    torch.manual_seed(0)
    m = build_light(input_size=(64, 48)).eval()
    keys = list(m.state_dict())
    x = torch.randn(2, 3, 48, 64)
    with torch.inference_mode():
        plain = m(x)
        mirrored = m(x.flip(-1)).flip(-1)
        m.flip_average = True
        both = m(x)
        mirror_of_both = m(x.flip(-1)).flip(-1)
    assert not torch.allclose(plain, mirrored, atol=1e-4), "a random net is not symmetric"
    assert torch.allclose(both, 0.5 * (plain + mirrored), atol=1e-5)
    assert torch.allclose(mirror_of_both, both, atol=1e-5), "the average is mirror-symmetric"
    assert list(m.state_dict()) == keys
    m.train()
    torch.manual_seed(1)
    a = m(x)
    m.flip_average = False
    torch.manual_seed(1)
    assert torch.allclose(a, m(x)), "training runs one view"
