"""Training and evaluation samples from VPEC sequences: crops, class targets, augmentation."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
import torch
from torch.utils.data import Dataset

from vpec_skills.data.sequence import SequenceReader, find_sequences
from vpec_skills.errors import InvalidInputError
from vpec_skills.pressure import pixel_area_map, pressure_to_class, total_force
from vpec_skills.types import apply_homography
from vpec_vpecnet.preprocess import (
    VAL_SCALE,
    Crop,
    crop_for,
    crop_image,
    crop_sensor_pressure,
    normalise,
)

SPLIT_FILE = "split.json"


@dataclass(frozen=True)
class Augment:
    """VPEC's training augmentation, with brightness and contrast that really change the image.

    Attributes:
        rotation_deg: rotation drawn from U(-r, r).
        translate: crop-centre shift drawn from U(-t, t) of the half-span, per axis.
        scale: crop scale drawn from U(lo, hi) (larger = zoomed out).
        hflip: probability of a left-right flip.
        vflip: probability of an up-down flip (VPEC's flip).
        brightness: additive shift drawn from U(-b, b), in [0, 1] image units.
        contrast: gain about the image mean drawn from U(1 - c, 1 + c).
    """

    rotation_deg: float = 10.0
    translate: float = 0.1
    scale: tuple[float, float] = (1.0, 1.2)
    hflip: float = 0.5
    vflip: float = 0.5
    brightness: float = 0.2
    contrast: float = 0.2


def brightness_contrast(
    rgb: npt.NDArray[np.uint8], brightness: float, contrast: float
) -> npt.NDArray[np.uint8]:
    """Scale contrast about the image mean by ``contrast`` and add ``brightness`` (0..1 units)."""
    x = rgb.astype(np.float32)
    m = float(x.mean())
    y = (x - m) * contrast + m + brightness * 255.0
    out: npt.NDArray[np.uint8] = np.clip(y, 0, 255).astype(np.uint8)
    return out


def read_split(root: str | os.PathLike[str]) -> dict[str, list[str]]:
    """The train/test split of a campaign folder: sequence names relative to ``root``."""
    p = Path(root) / SPLIT_FILE
    if not p.is_file():
        raise InvalidInputError(f"{root} has no {SPLIT_FILE}; run `vpec data synth` first")
    doc = json.loads(p.read_text())
    return {"train": list(doc.get("train", [])), "test": list(doc.get("test", []))}


def split_sequences(
    root: str | os.PathLike[str], part: str, gripper: str | None = None
) -> list[Path]:
    """Finished sequences of one part ("train" / "test") of a campaign folder.

    Without a split file, every sequence under ``root`` is taken. With ``gripper``, only that
    gripper's sequences.
    """
    r = Path(root)
    if not (r / SPLIT_FILE).is_file():
        seqs = find_sequences(r)
    else:
        seqs = [r / n for n in read_split(r)[part] if (r / n / "metadata.json").is_file()]
    if gripper is not None:
        seqs = [p for p in seqs if SequenceReader(p).gripper == gripper]
    return seqs


HARD_FORCE_N = 1.0
"""Contacts lighter than this (N, on the whole sensor) are hard items."""
HARD_HOVER_M = 0.004
"""Frames without contact whose fingertip is closer than this (m) to the surface are hard."""


class PressureCrops(Dataset[tuple[torch.Tensor, ...]]):
    """(normalised crop (3, H, W), class target (H, W)) for every (sequence, frame, camera).

    Args:
        sequences: sequence folders.
        size: the network input (width, height).
        gripper: whose pressure bins make the classes; default each sequence's own.
        augment: training augmentation, or None for VPEC's test-time crop.
        seed: seeds the augmentation (each worker and index gets its own stream).
        frame_step: take every n-th frame.
        cameras: the cameras to use; default all.
        target_size: (width, height) of the un-augmented pressure target, when it differs from
            ``size`` (evaluation at VPEC's 480 x 384 for a smaller network).
        patch: train on (width, height) windows of the augmented crop instead of all of it. The
            network is fully convolutional, so this is another random crop; it makes a step
            several times cheaper on a CPU.
        patch_contact: probability that a window is centred near a pressed taxel, or, in a
            frame without contact whose sequence recorded the fingertips (``tips_m`` in its
            frame info), near a fingertip: the hard negatives of a tip close to the surface.
        forces: also give each item's per-pixel surface area (m^2, (H, W)) and the true force
            on its crop (N, the recorded pressure integrated over that area), for the
            training's force loss.
    """

    def __init__(
        self,
        sequences: list[Path],
        size: tuple[int, int],
        gripper: str | None = None,
        augment: Augment | None = None,
        seed: int = 0,
        frame_step: int = 1,
        cameras: list[int] | None = None,
        target_size: tuple[int, int] | None = None,
        patch: tuple[int, int] | None = None,
        patch_contact: float = 0.7,
        forces: bool = False,
    ) -> None:
        self.size = size
        self.forces = forces
        self.target_size = target_size or size
        self.patch = patch
        self.patch_contact = patch_contact
        self.augment = augment
        self.seed = seed
        self.readers = [SequenceReader(p) for p in sequences]
        self.gripper = gripper
        self.epoch = 0
        self.items: list[tuple[int, int, int]] = []
        for i, r in enumerate(self.readers):
            g = gripper or r.gripper
            if g is None:
                raise InvalidInputError(f"{r.path} does not say its gripper; pass gripper=")
            cams = range(r.num_cameras) if cameras is None else cameras
            for t in range(0, r.num_frames, max(1, frame_step)):
                self.items += [(i, t, c) for c in cams if c < r.num_cameras]

    def __len__(self) -> int:
        return len(self.items)

    def sensor_force(self, index: int) -> float:
        """Item ``index``'s total force on the whole sensor (N), from its recorded pressure."""
        i, t, _ = self.items[index]
        return self.readers[i].sensor_frame(t).force

    def sample(self, index: int) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.float64]]:
        """The RGB crop (H, W, 3) and crop-space pressure (Pa) of item ``index``."""
        rgb, p, _ = self.sample_with_area(index)
        return rgb, p

    def sample_with_area(self, index: int) -> tuple[npt.NDArray[np.uint8],
                                                    npt.NDArray[np.float64],
                                                    npt.NDArray[np.float64] | None]:
        """:meth:`sample` and, with ``forces``, the surface area (m^2) of each crop pixel
        (flipped with the crop; None without ``forces``)."""
        i, t, c = self.items[index]
        r = self.readers[i]
        img = r.image(t, c)
        cal = r.calibration(c)
        pressure = r.pressure_kpa(t) * 1000.0
        a = self.augment
        if a is None:
            fsize = (img.shape[1], img.shape[0])
            crop = crop_for(cal.homography, fsize, self.size, scale=VAL_SCALE)
            tcrop = crop_for(cal.homography, fsize, self.target_size, scale=VAL_SCALE)
            target = crop_sensor_pressure(pressure, r.pitch, cal.homography, tcrop)
            return crop_image(img, crop), target, self._area(tcrop, cal.homography)
        rng = np.random.default_rng([self.seed, self.epoch, index])
        crop = crop_for(
            cal.homography,
            (img.shape[1], img.shape[0]),
            self.size,
            scale=float(rng.uniform(*a.scale)),
            rotation_deg=float(rng.uniform(-a.rotation_deg, a.rotation_deg)),
            translate=(float(rng.uniform(-a.translate, a.translate)),
                       float(rng.uniform(-a.translate, a.translate))),
        )
        if self.patch is not None:
            crop = self._window(crop, cal.homography, pressure, r.pitch, rng, _tips(r, t))
        rgb = crop_image(img, crop)
        p = crop_sensor_pressure(pressure, r.pitch, cal.homography, crop)
        area = self._area(crop, cal.homography)
        if rng.random() < a.hflip:
            rgb, p = rgb[:, ::-1], p[:, ::-1]
            area = None if area is None else area[:, ::-1]
        if rng.random() < a.vflip:
            rgb, p = rgb[::-1], p[::-1]
            area = None if area is None else area[::-1]
        rgb = brightness_contrast(
            np.ascontiguousarray(rgb),
            float(rng.uniform(-a.brightness, a.brightness)),
            float(rng.uniform(1 - a.contrast, 1 + a.contrast)),
        )
        return rgb, np.ascontiguousarray(p), None if area is None else np.ascontiguousarray(area)

    def _area(self, crop: Crop, homography: npt.NDArray[np.float64]
              ) -> npt.NDArray[np.float64] | None:
        if not self.forces:
            return None
        return pixel_area_map(crop.surface_homography(homography), *crop.size)

    def _window(self, crop: Crop, homography: npt.NDArray[np.float64],
                pressure: npt.NDArray[np.float64], pitch: float,
                rng: np.random.Generator, tips: npt.NDArray[np.float64] | None = None) -> Crop:
        assert self.patch is not None
        pw, ph = self.patch
        W, H = crop.size
        rows, cols = np.nonzero(pressure > 0)
        if len(rows):
            k = int(rng.integers(len(rows)))
            anchor = np.array([[(cols[k] + 0.5) * pitch, (rows[k] + 0.5) * pitch]])
        elif tips is not None and len(tips):
            anchor = tips[[int(rng.integers(len(tips)))], :2]
        else:
            anchor = None
        if anchor is not None and rng.random() < self.patch_contact:
            c = apply_homography(crop.surface_homography(homography), anchor)[0]
            c = c + rng.uniform(-0.3, 0.3, 2) * np.array([pw, ph])
        else:
            c = rng.uniform([0, 0], [W, H])
        u0 = float(np.clip(round(c[0] - pw / 2), 0, max(0, W - pw)))
        v0 = float(np.clip(round(c[1] - ph / 2), 0, max(0, H - ph)))
        T = np.array([[1, 0, -u0], [0, 1, -v0], [0, 0, 1]], dtype=np.float64)
        return Crop(A=T @ crop.A, size=(pw, ph), frame_size=crop.frame_size)

    def hard_items(self, light_force_n: float = HARD_FORCE_N,
                   hover_m: float = HARD_HOVER_M) -> npt.NDArray[np.bool_]:
        """Which items are at the edge of contact, where a touch and a hover look alike.

        A hard item is a contact whose sensor force is under ``light_force_n`` (a first touch,
        a light slide), or a frame without contact whose lowest recorded fingertip is within
        ``hover_m`` of the surface (the phantoms' frames). Forces come from the frame info the
        simulated campaigns record (``force_n``), else from the pressure frame; frames without
        recorded fingertips are never hard hovers.
        """
        cache: dict[tuple[int, int], bool] = {}
        out = np.zeros(len(self.items), dtype=bool)
        for k, (i, t, _) in enumerate(self.items):
            if (i, t) not in cache:
                r = self.readers[i]
                info = r.frame_info[t] if t < len(r.frame_info) else {}
                force = info.get("force_n")
                f = float(force) if force is not None else r.sensor_frame(t).force
                if f > 0:
                    cache[i, t] = f < light_force_n
                else:
                    tips = _tips(r, t)
                    cache[i, t] = tips is not None and float(tips[:, 2].min()) < hover_m
            out[k] = cache[i, t]
        return out

    def gripper_of(self, index: int) -> str:
        """The gripper whose bins label item ``index``."""
        g = self.gripper or self.readers[self.items[index][0]].gripper
        assert g is not None
        return g

    def __getitem__(self, index: int) -> tuple[torch.Tensor, ...]:
        """(normalised crop, class target) and, with ``forces``, (pixel areas, true force)."""
        rgb, p, area = self.sample_with_area(index)
        y = pressure_to_class(p, self.gripper_of(index))
        out = (torch.from_numpy(normalise(rgb)), torch.from_numpy(y))
        if area is None:
            return out
        force = torch.tensor(total_force(p, area), dtype=torch.float32)
        return (*out, torch.from_numpy(area.astype(np.float32)), force)

    def raw(self, index: int) -> tuple[torch.Tensor, torch.Tensor]:
        """(normalised crop, crop-space pressure in Pa) for evaluation."""
        rgb, p = self.sample(index)
        return torch.from_numpy(normalise(rgb)), torch.from_numpy(p.astype(np.float32))


def _tips(reader: SequenceReader, t: int) -> npt.NDArray[np.float64] | None:
    """Fingertip positions (surface frame, m) of frame ``t``, when the sequence recorded them."""
    info = reader.frame_info[t] if t < len(reader.frame_info) else {}
    tips = info.get("tips_m")
    return None if tips is None else np.asarray(tips, dtype=np.float64).reshape(-1, 3)


def resize_logits(logits: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Bilinearly resize (N, C, h, w) logits to (width, height) ``size``."""
    if (logits.shape[-1], logits.shape[-2]) == size:
        return logits
    return torch.nn.functional.interpolate(
        logits, size=(size[1], size[0]), mode="bilinear", align_corners=False
    )
