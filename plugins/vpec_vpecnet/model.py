"""VPEC-Net in plain torch: the paper's FPN on SE-ResNeXt50-32x4d (``full``) and a ``light`` net.

``full`` reproduces ``segmentation_models_pytorch.FPN(encoder_name="se_resnext50_32x4d",
classes=9)`` module for module, with the same parameter names, so VPEC's released state dicts
(``stretch_nopinch_59.pt``, ``soft_nopinch_59.pt``) load with ``strict=True`` and give the same
logits. ``light`` keeps the interface (RGB crop in, 9-class logits at the input size out) but is
sized for real-time control on two CPU cores: a narrow residual encoder and a narrow FPN, run
on a smaller crop.
"""

from __future__ import annotations

import itertools
import math
from collections import OrderedDict
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

NUM_CLASSES = 9
VARIANTS = ("full", "light")

FULL_INPUT_SIZE = (480, 384)
"""(width, height) of VPEC's network input."""

LIGHT_INPUT_SIZE = (240, 192)
"""(width, height) the light variant runs at."""


# --- SE-ResNeXt50-32x4d encoder (names as pretrainedmodels' SENet / smp's SENetEncoder) -------


class SEModule(nn.Module):
    """Squeeze-and-excitation: channel gates from global average pooling."""

    def __init__(self, channels: int, reduction: int) -> None:
        super().__init__()
        self.avg_pool = nn.AdaptiveAvgPool2d(1)
        self.fc1 = nn.Conv2d(channels, channels // reduction, kernel_size=1, padding=0)
        self.relu = nn.ReLU(inplace=True)
        self.fc2 = nn.Conv2d(channels // reduction, channels, kernel_size=1, padding=0)
        self.sigmoid = nn.Sigmoid()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        s: torch.Tensor = self.sigmoid(self.fc2(self.relu(self.fc1(self.avg_pool(x)))))
        return x * s


class SEResNeXtBottleneck(nn.Module):
    """ResNeXt bottleneck (stride in the grouped 3x3) with an SE gate before the residual add."""

    expansion = 4

    def __init__(
        self,
        inplanes: int,
        planes: int,
        groups: int,
        reduction: int,
        stride: int = 1,
        downsample: nn.Module | None = None,
        base_width: int = 4,
    ) -> None:
        super().__init__()
        width = math.floor(planes * (base_width / 64)) * groups
        self.conv1 = nn.Conv2d(inplanes, width, kernel_size=1, bias=False, stride=1)
        self.bn1 = nn.BatchNorm2d(width)
        self.conv2 = nn.Conv2d(
            width, width, kernel_size=3, stride=stride, padding=1, groups=groups, bias=False
        )
        self.bn2 = nn.BatchNorm2d(width)
        self.conv3 = nn.Conv2d(width, planes * 4, kernel_size=1, bias=False)
        self.bn3 = nn.BatchNorm2d(planes * 4)
        self.relu = nn.ReLU(inplace=True)
        self.se_module = SEModule(planes * 4, reduction=reduction)
        self.downsample = downsample
        self.stride = stride

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        residual = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.relu(self.bn2(self.conv2(out)))
        out = self.bn3(self.conv3(out))
        y: torch.Tensor = self.relu(self.se_module(out) + residual)
        return y


class SEResNeXtEncoder(nn.Module):
    """SE-ResNeXt50-32x4d without its classifier; returns the 6 feature maps smp's FPN uses."""

    out_channels = (3, 64, 256, 512, 1024, 2048)

    def __init__(self, layers: tuple[int, ...] = (3, 4, 6, 3), groups: int = 32) -> None:
        super().__init__()
        self.inplanes = 64
        self.layer0 = nn.Sequential(
            OrderedDict(
                [
                    ("conv1", nn.Conv2d(3, 64, kernel_size=7, stride=2, padding=3, bias=False)),
                    ("bn1", nn.BatchNorm2d(64)),
                    ("relu1", nn.ReLU(inplace=True)),
                    ("pool", nn.MaxPool2d(3, stride=2, ceil_mode=True)),
                ]
            )
        )
        self.layer1 = self._make_layer(64, layers[0], groups, stride=1)
        self.layer2 = self._make_layer(128, layers[1], groups, stride=2)
        self.layer3 = self._make_layer(256, layers[2], groups, stride=2)
        self.layer4 = self._make_layer(512, layers[3], groups, stride=2)

    def _make_layer(self, planes: int, blocks: int, groups: int, stride: int) -> nn.Sequential:
        downsample = None
        if stride != 1 or self.inplanes != planes * 4:
            downsample = nn.Sequential(
                nn.Conv2d(self.inplanes, planes * 4, kernel_size=1, stride=stride, bias=False),
                nn.BatchNorm2d(planes * 4),
            )
        mods = [SEResNeXtBottleneck(self.inplanes, planes, groups, 16, stride, downsample)]
        self.inplanes = planes * 4
        mods += [SEResNeXtBottleneck(self.inplanes, planes, groups, 16) for _ in range(1, blocks)]
        return nn.Sequential(*mods)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        feats = [x]
        l0: Any = self.layer0
        x = l0.relu1(l0.bn1(l0.conv1(x)))
        feats.append(x)
        x = self.layer1(l0.pool(x))
        feats.append(x)
        for layer in (self.layer2, self.layer3, self.layer4):
            x = layer(x)
            feats.append(x)
        return feats


# --- FPN decoder (names as smp's FPNDecoder) -----------------------------------------------------


class Conv3x3GNReLU(nn.Module):
    """3x3 conv, GroupNorm(32), ReLU, then an optional bilinear x2 upsampling."""

    def __init__(
        self, in_channels: int, out_channels: int, upsample: bool = False, groups: int = 32
    ) -> None:
        super().__init__()
        self.upsample = upsample
        self.block = nn.Sequential(
            nn.Conv2d(in_channels, out_channels, (3, 3), stride=1, padding=1, bias=False),
            nn.GroupNorm(groups, out_channels),
            nn.ReLU(inplace=True),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.block(x)
        if self.upsample:
            x = F.interpolate(x, scale_factor=2.0, mode="bilinear", align_corners=True)
        return x


class FPNBlock(nn.Module):
    """Top-down step: nearest x2 upsampling plus a 1x1 lateral connection."""

    def __init__(self, pyramid_channels: int, skip_channels: int) -> None:
        super().__init__()
        self.skip_conv = nn.Conv2d(skip_channels, pyramid_channels, kernel_size=1)

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        x = F.interpolate(x, size=skip.shape[-2:], mode="nearest")
        y: torch.Tensor = x + self.skip_conv(skip)
        return y


class SegmentationBlock(nn.Module):
    """Brings one pyramid level to 1/4 resolution with ``n_upsamples`` conv + x2 steps."""

    def __init__(
        self, in_channels: int, out_channels: int, n_upsamples: int = 0, groups: int = 32
    ) -> None:
        super().__init__()
        blocks = [Conv3x3GNReLU(in_channels, out_channels, bool(n_upsamples), groups)]
        for _ in range(1, n_upsamples):
            blocks.append(Conv3x3GNReLU(out_channels, out_channels, True, groups))
        self.block = nn.Sequential(*blocks)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y: torch.Tensor = self.block(x)
        return y


class FPNDecoder(nn.Module):
    """smp's FPN decoder: p5..p2, per-level segmentation blocks summed, spatial dropout."""

    def __init__(
        self,
        encoder_channels: tuple[int, ...],
        pyramid_channels: int = 256,
        segmentation_channels: int = 128,
        dropout: float = 0.2,
        gn_groups: int = 32,
    ) -> None:
        super().__init__()
        c = encoder_channels[::-1]
        self.p5 = nn.Conv2d(c[0], pyramid_channels, kernel_size=1)
        self.p4 = FPNBlock(pyramid_channels, c[1])
        self.p3 = FPNBlock(pyramid_channels, c[2])
        self.p2 = FPNBlock(pyramid_channels, c[3])
        self.seg_blocks = nn.ModuleList(
            [
                SegmentationBlock(pyramid_channels, segmentation_channels, n, gn_groups)
                for n in (3, 2, 1, 0)
            ]
        )
        self.dropout = nn.Dropout2d(p=dropout, inplace=True)

    def forward(self, features: list[torch.Tensor]) -> torch.Tensor:
        c2, c3, c4, c5 = features[-4:]
        p5 = self.p5(c5)
        p4 = self.p4(p5, c4)
        p3 = self.p3(p4, c3)
        p2 = self.p2(p3, c2)
        out = self.seg_blocks[0](p5)
        for block, p in zip(list(self.seg_blocks)[1:], (p4, p3, p2), strict=True):
            y = block(p)
            if y.shape[-2:] != out.shape[-2:]:
                out = F.interpolate(out, size=y.shape[-2:], mode="bilinear", align_corners=True)
            out = out + y
        res: torch.Tensor = self.dropout(out)
        return res


class SegmentationHead(nn.Sequential):
    """1x1 conv to class logits and bilinear x``upsampling`` (align_corners, as smp)."""

    def __init__(self, in_channels: int, classes: int, upsampling: int = 4) -> None:
        super().__init__(
            nn.Conv2d(in_channels, classes, kernel_size=1, padding=0),
            nn.UpsamplingBilinear2d(scale_factor=upsampling) if upsampling > 1 else nn.Identity(),
            nn.Identity(),
        )


class FineBlock(nn.Module):
    """Brings the decoder's 1/4-resolution output to 1/2 with the encoder's stride-2 features.

    At 1/4 resolution a 240 x 192 crop gives a 60 x 48 logit grid, too coarse for fingertip
    contacts a few pixels wide: even the true class map, pooled to that grid and upsampled,
    reaches only ~65% contact IoU. This residual step (``x`` upsampled plus a correction from
    ``cat(x, skip)``) lifts that bound to ~85%. Its last convolution starts at zero, so a
    model without it, loaded into one with it, gives the same logits.
    """

    def __init__(self, channels: int, skip_channels: int, hidden: int) -> None:
        super().__init__()
        self.hidden = hidden
        self.mix = nn.Sequential(
            nn.Conv2d(channels + skip_channels, hidden, 3, padding=1, bias=False),
            nn.BatchNorm2d(hidden),
            nn.ReLU(inplace=True),
        )
        self.out = nn.Conv2d(hidden, channels, 3, padding=1, bias=False)
        nn.init.zeros_(self.out.weight)

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=True)
        y: torch.Tensor = x + self.out(self.mix(torch.cat([x, skip], dim=1)))
        return y


class FPN(nn.Module):
    """Encoder + FPN decoder (+ the light variant's optional :class:`FineBlock`) + head;
    ``forward`` returns logits (N, classes, H, W).

    ``flip_average`` (off by default, not part of the weights): in eval mode, ``forward`` also
    runs the left-right mirror of each input and averages its mirrored-back logits with the
    input's: test-time augmentation at twice the network's work.
    """

    def __init__(
        self,
        encoder: nn.Module,
        encoder_channels: tuple[int, ...],
        classes: int = NUM_CLASSES,
        pyramid_channels: int = 256,
        segmentation_channels: int = 128,
        dropout: float = 0.2,
        variant: str = "full",
        input_size: tuple[int, int] = FULL_INPUT_SIZE,
        stride: int = 32,
        gn_groups: int = 32,
        fine_channels: int = 0,
    ) -> None:
        super().__init__()
        self.encoder = encoder
        self.decoder = FPNDecoder(
            encoder_channels, pyramid_channels, segmentation_channels, dropout, gn_groups
        )
        self.fine: FineBlock | None = None
        if fine_channels:
            self.fine = FineBlock(segmentation_channels, encoder_channels[1], fine_channels)
        self.segmentation_head = SegmentationHead(
            segmentation_channels, classes, upsampling=2 if self.fine is not None else 4
        )
        self.variant = variant
        self.input_size = input_size
        self.stride = stride
        self.classes = classes
        self.flip_average = False

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h, w = x.shape[-2:]
        if h % self.stride or w % self.stride:
            raise ValueError(
                f"input {w} x {h} must be divisible by {self.stride} for the {self.variant} model"
            )
        if self.flip_average and not self.training:
            n = x.shape[0]
            both = self._logits(torch.cat([x, x.flip(-1)]))
            return 0.5 * (both[:n] + both[n:].flip(-1))
        return self._logits(x)

    def _logits(self, x: torch.Tensor) -> torch.Tensor:
        feats = self.encoder(x)
        d = self.decoder(feats)
        if self.fine is not None:
            d = self.fine(d, feats[1])
        out: torch.Tensor = self.segmentation_head(d)
        return out


# --- The light encoder ------------------------------------------------------------------------


class _ConvBNReLU(nn.Sequential):
    def __init__(self, cin: int, cout: int, k: int = 3, stride: int = 1, groups: int = 1) -> None:
        super().__init__(
            nn.Conv2d(cin, cout, k, stride=stride, padding=k // 2, groups=groups, bias=False),
            nn.BatchNorm2d(cout),
            nn.ReLU(inplace=True),
        )


class _BasicBlock(nn.Module):
    """ResNet basic block (two 3x3 convs), with a 1x1 projection when the shape changes."""

    def __init__(self, cin: int, cout: int, stride: int = 1) -> None:
        super().__init__()
        self.conv1 = _ConvBNReLU(cin, cout, 3, stride)
        self.conv2 = nn.Sequential(
            nn.Conv2d(cout, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout)
        )
        self.proj: nn.Module = nn.Identity()
        if stride != 1 or cin != cout:
            self.proj = nn.Sequential(
                nn.Conv2d(cin, cout, 1, stride=stride, bias=False), nn.BatchNorm2d(cout)
            )
        self.relu = nn.ReLU(inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y: torch.Tensor = self.relu(self.conv2(self.conv1(x)) + self.proj(x))
        return y


class LightEncoder(nn.Module):
    """A narrow ResNet-style encoder with the same 6-level output layout as the full one."""

    def __init__(self, widths: tuple[int, ...] = (16, 24, 32, 64, 96)) -> None:
        super().__init__()
        w0, w1, w2, w3, w4 = widths
        self.stem = _ConvBNReLU(3, w0, 3, stride=2)
        self.layer1 = nn.Sequential(_BasicBlock(w0, w1, 2))
        self.layer2 = nn.Sequential(_BasicBlock(w1, w2, 2), _BasicBlock(w2, w2))
        self.layer3 = nn.Sequential(_BasicBlock(w2, w3, 2), _BasicBlock(w3, w3))
        self.layer4 = nn.Sequential(_BasicBlock(w3, w4, 2), _BasicBlock(w4, w4))
        self.out_channels = (3, *widths)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        feats = [x]
        for layer in (self.stem, self.layer1, self.layer2, self.layer3, self.layer4):
            x = layer(x)
            feats.append(x)
        return feats


# --- Builders ---------------------------------------------------------------------------------


def build_full(classes: int = NUM_CLASSES) -> FPN:
    """smp's ``FPN("se_resnext50_32x4d", classes=9)``, same names, no pretrained weights."""
    enc = SEResNeXtEncoder()
    return FPN(enc, enc.out_channels, classes, variant="full", input_size=FULL_INPUT_SIZE)


LIGHT_CONFIG: dict[str, Any] = {
    "widths": (16, 24, 32, 64, 96),
    "pyramid_channels": 48,
    "segmentation_channels": 32,
    "dropout": 0.1,
    "gn_groups": 8,
    "input_size": LIGHT_INPUT_SIZE,
    "fine_channels": 16,
}
"""The light variant's shape. ``fine_channels`` = 0 is the first layout (logits at 1/4
resolution, the bundled models before the :class:`FineBlock`); checkpoints that do not name it
are read as that."""


def build_light(classes: int = NUM_CLASSES, **overrides: Any) -> FPN:
    """The light variant: a narrow encoder and FPN, run at :data:`LIGHT_INPUT_SIZE`."""
    cfg = {**LIGHT_CONFIG, **overrides}
    enc = LightEncoder(tuple(cfg["widths"]))
    return FPN(
        enc,
        enc.out_channels,
        classes,
        pyramid_channels=int(cfg["pyramid_channels"]),
        segmentation_channels=int(cfg["segmentation_channels"]),
        dropout=float(cfg["dropout"]),
        variant="light",
        input_size=(int(cfg["input_size"][0]), int(cfg["input_size"][1])),
        stride=16,
        gn_groups=int(cfg["gn_groups"]),
        fine_channels=int(cfg["fine_channels"]),
    )


def build_model(variant: str = "light", classes: int = NUM_CLASSES, **overrides: Any) -> FPN:
    """Build ``"full"`` or ``"light"``."""
    if variant == "full":
        return build_full(classes)
    if variant == "light":
        return build_light(classes, **overrides)
    raise ValueError(f"unknown VPEC-Net variant {variant!r}; variants: {', '.join(VARIANTS)}")


def _fused(conv: nn.Conv2d, bn: nn.BatchNorm2d) -> nn.Conv2d:
    """``conv`` followed by ``bn`` (in eval mode) as one convolution."""
    assert bn.running_var is not None and bn.running_mean is not None
    scale = bn.weight.detach() / torch.sqrt(bn.running_var + bn.eps)
    fused = nn.Conv2d(conv.in_channels, conv.out_channels, conv.kernel_size,  # type: ignore[arg-type]
                      conv.stride, conv.padding, conv.dilation, conv.groups,  # type: ignore[arg-type]
                      bias=True)
    b = conv.bias.detach() if conv.bias is not None else torch.zeros_like(bn.running_mean)
    with torch.no_grad():
        fused.weight.copy_(conv.weight.detach() * scale.reshape(-1, 1, 1, 1))
        fused.bias.copy_((b - bn.running_mean) * scale + bn.bias.detach())  # type: ignore[union-attr]
    return fused


def fuse_batchnorm(model: nn.Module) -> nn.Module:
    """Fold every Conv2d -> BatchNorm2d pair inside an ``nn.Sequential`` into one conv.

    For inference only (the model must be in eval mode; parameter names change). The light
    encoder is built of such pairs, so this saves a pass over each of its feature maps.
    """
    for mod in model.modules():
        if not isinstance(mod, nn.Sequential):
            continue
        names = list(mod._modules)
        for a, b in itertools.pairwise(names):
            conv, bn = mod._modules[a], mod._modules[b]
            if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
                mod._modules[a] = _fused(conv, bn)
                mod._modules[b] = nn.Identity()
    return model
