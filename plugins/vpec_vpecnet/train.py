"""Training VPEC-Net as the paper does: 9-class cross-entropy, Adam 1e-3 -> 1e-4, augmentation.

Runs on the CPU, one GPU, or several through ``torchrun`` (DistributedDataParallel: each rank
draws its own batches; rank 0 validates, logs and saves). Checkpoints hold the model, the
optimiser and the step, so ``resume`` continues where a run stopped.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import torch
import torch.distributed as dist
from torch import nn
from torch.utils.data import DataLoader, Sampler

from vpec_skills.errors import CheckpointError, InvalidInputError
from vpec_skills.pressure import class_values
from vpec_skills.types import check_gripper
from vpec_skills.utils import progress
from vpec_vpecnet.checkpoint import (
    FORMAT,
    atomic_save,
    model_config,
    model_from_checkpoint,
    model_path,
    read_checkpoint,
    save_model,
)
from vpec_vpecnet.dataset import Augment, PressureCrops, split_sequences
from vpec_vpecnet.decode import CLASS, MAGNITUDES
from vpec_vpecnet.evaluate import eval_dataset, evaluate_model
from vpec_vpecnet.model import FPN, build_model


@dataclass
class TrainConfig:
    """What one training run does.

    Attributes:
        data: campaign folders (``vpec data synth --out``) or folders of sequences.
        out: the run folder: ``last.pt`` (resumable), ``model.pt`` (deployable, the last
            step), ``best.pt`` (deployable, the best validation so far), ``log.jsonl``.
        gripper: whose pressure bins to learn; default the sequences' own.
        variant: "light" or "full".
        steps: optimiser steps.
        batch_size: per process.
        lr: initial learning rate; it drops x0.1 after ``lr_drop_fraction`` of the steps.
        val_every: validate every this many steps (0: only at the end).
        val_frames: held-out frames per validation.
        ckpt_every: save ``last.pt`` every this many steps.
        resume: continue from ``out/last.pt`` when it exists.
        device: torch device; default CUDA when present.
        threads: torch CPU threads.
        workers: data-loading worker processes.
        seed: seeds the batches and the augmentation.
        augment: use the training augmentation.
        input_size: (width, height) override of the light variant's input size.
        fine_channels: the light variant's fine block width (0: logits at 1/4 resolution, the
            first layout); default the current layout's.
        patch: train on (width, height) windows of each augmented crop (a cheaper step).
        patch_contact: probability that a window is centred near a pressed taxel (in a frame
            without contact, near a recorded fingertip; see :class:`PressureCrops`).
        nonzero_weight: cross-entropy weight of classes 1-8 relative to class 0 (VPEC's
            ``FORCE_CLASSIFICATION_NONZERO_WEIGHT``; 1 in its released configs).
        magnitude_weight: weight of :func:`magnitude_loss` beside the cross-entropy (0: the
            paper's loss alone).
        frame_weight: weight of :func:`frame_loss` beside the cross-entropy (0: the paper's
            loss alone).
        force_weight: weight of :func:`force_loss` beside the cross-entropy (0: the paper's
            loss alone).
        val_magnitude: the magnitude rule validation decodes with ("class": VPEC's; "geometric"
            ranks a run that learns the pressure's size, such as one trained with the
            magnitude loss, the way it will be used; see :mod:`vpec_vpecnet.decode`).
        model_out: also write the deployable fp16 model here.
        init: start from this checkpoint's weights (a bundled model, a released VPEC state dict,
            an earlier run), with a fresh optimiser and learning-rate schedule; ignored when
            resuming.
        time_limit_s: stop early (and save) after this many seconds of training.
        hard_weight: how much likelier a batch draws a hard item
            (:meth:`PressureCrops.hard_items`: contacts under 1 N, hovers within 4 mm) than
            any other (1: uniform, as the paper).
        cameras: train (and validate) on these cameras of each sequence only (default all);
            the deployable models record them as ``train_cameras``, so ``vpec evaluate
            --views loo`` tests on the others: the paper's "train on three, test on the
            fourth".
    """

    data: list[str]
    out: str
    gripper: str | None = None
    variant: str = "light"
    steps: int = 2000
    batch_size: int = 8
    lr: float = 1e-3
    lr_drop_fraction: float = 1.0 / 6.0
    val_every: int = 500
    val_frames: int = 200
    ckpt_every: int = 200
    resume: bool = False
    device: str | None = None
    threads: int | None = None
    workers: int = 0
    seed: int = 0
    augment: bool = True
    input_size: tuple[int, int] | None = None
    fine_channels: int | None = None
    patch: tuple[int, int] | None = None
    patch_contact: float = 0.7
    nonzero_weight: float = 1.0
    magnitude_weight: float = 0.0
    frame_weight: float = 0.0
    force_weight: float = 0.0
    val_magnitude: str = CLASS
    model_out: str | None = None
    init: str | None = None
    cameras: list[int] | None = None
    time_limit_s: float | None = None
    hard_weight: float = 1.0
    show_progress: bool = True
    extra: dict[str, Any] = field(default_factory=dict)


class RandomBatches(Sampler[list[int]]):
    """Endless random batches, reproducible from (seed, rank) and resumable from a step.

    With ``weights`` (one per item, >= 0, not all 0) an item is drawn in proportion to its
    weight, with replacement; without, uniformly.
    """

    def __init__(self, n: int, batch: int, steps: int, seed: int, rank: int = 0,
                 start: int = 0, weights: npt.NDArray[np.float64] | None = None) -> None:
        self.n, self.batch, self.steps = n, batch, steps
        self.seed, self.rank, self.start = seed, rank, start
        self.p: npt.NDArray[np.float64] | None = None
        if weights is not None:
            w = np.asarray(weights, dtype=np.float64)
            if w.shape != (n,) or not np.all(np.isfinite(w)) or w.min() < 0 or w.sum() <= 0:
                raise InvalidInputError(f"batch weights must be {n} finite values >= 0, "
                                        "not all 0")
            self.p = w / w.sum()

    def __len__(self) -> int:
        return max(0, self.steps - self.start)

    def __iter__(self) -> Iterator[list[int]]:
        for step in range(self.start, self.steps):
            rng = np.random.default_rng([self.seed, self.rank, step])
            if self.p is None:
                yield [int(i) for i in rng.integers(0, self.n, self.batch)]
            else:
                yield [int(i) for i in rng.choice(self.n, self.batch, p=self.p)]


def lr_at(step: int, cfg: TrainConfig) -> float:
    """Adam's learning rate at ``step``: ``lr``, then ``lr / 10`` after the drop."""
    return cfg.lr if step < math.ceil(cfg.steps * cfg.lr_drop_fraction) else cfg.lr * 0.1


def _dist_info() -> tuple[int, int, int]:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local = int(os.environ.get("LOCAL_RANK", "0"))
    return world, rank, local


def _gather_sequences(data: list[str], part: str, gripper: str | None) -> list[Path]:
    seqs: list[Path] = []
    for d in data:
        if not Path(d).exists():
            raise InvalidInputError(f"training data folder {d} does not exist")
        seqs += split_sequences(d, part, gripper)
    return seqs


def _infer_gripper(ds: PressureCrops) -> str:
    grippers = {r.gripper for r in ds.readers}
    if len(grippers) != 1 or None in grippers:
        raise InvalidInputError(
            f"the sequences are for grippers {sorted(map(str, grippers))}; pass one --gripper"
        )
    g = grippers.pop()
    assert g is not None
    return check_gripper(g)


def _stop(local: bool, distributed: bool, device: torch.device) -> bool:
    """Whether to stop; under DDP every rank stops when any rank wants to (same step count)."""
    if not distributed:
        return local
    flag = torch.tensor([1.0 if local else 0.0], device=device)
    dist.all_reduce(flag, op=dist.ReduceOp.MAX)
    return bool(flag.item() > 0)


def _net_config(model: FPN) -> dict[str, Any]:
    return {k: v for k, v in model_config(model).items() if k != "input_size"}


def _init_weights(model: FPN, path: str) -> None:
    """Copy a checkpoint's (or a bundled model's, by gripper name) weights into ``model``.

    The architecture must be the same, except that a light model without the fine block may
    start a run of one with it (the block starts as the identity, so training begins from the
    source model's own predictions), and that the input size may differ: the network is fully
    convolutional, so the same weights run at any size.
    """
    src = model_from_checkpoint(read_checkpoint(model_path(path, model.variant)))
    a, b = (_net_config(m) for m in (src, model))
    grows_fine = a.get("fine_channels") == 0 and {**a, "fine_channels": b.get("fine_channels")} == b
    if src.variant != model.variant or (a != b and not grows_fine):
        raise CheckpointError(
            f"cannot start from {path}: it holds a {src.variant} model configured "
            f"{a}, this run trains a {model.variant} model configured {b}"
        )
    missing, unexpected = model.load_state_dict(src.state_dict(), strict=not grows_fine)
    if unexpected or any(not k.startswith("fine.") for k in missing):
        raise CheckpointError(f"cannot start from {path}: keys missing {missing[:3]}, "
                              f"unexpected {unexpected[:3]}")


def _best_entry(history: list[dict[str, Any]], path: Path) -> dict[str, Any] | None:
    vals = [e for e in history if "val" in e]
    if not vals or not path.is_file():
        return None
    top = max(vals, key=lambda e: val_score(e["val"]))
    return {"step": top["step"], "val": top["val"], "path": str(path)}


def magnitude_loss(logits: torch.Tensor, target: torch.Tensor,
                   log2_values: torch.Tensor) -> torch.Tensor:
    """Mean |expected - true| log2 pressure over the pressed pixels, in pressure classes.

    Cross-entropy treats the 9 classes as unordered: a pixel at 1.5 kPa called 24 kPa costs
    what one called 3 kPa does, so a model unsure of the magnitude settles on the commonest
    class. This term is ordinal: the pressure classes' probabilities (renormalised without
    "no contact") give an expected log2 pressure, the quantity the ``geometric`` magnitude
    decoding reads, and it is pulled to the true class's. The classes are a factor of 2 apart,
    so 1.0 means one class off on average. Zero when no pixel is pressed.

    Args:
        logits: (N, 9, H, W).
        target: (N, H, W) class indices.
        log2_values: (9,) log2 of the class pressures (entry 0 unused).
    """
    pressed = target > 0
    if not bool(pressed.any()):
        return logits.sum() * 0.0
    q = logits[:, 1:].softmax(dim=1)
    expected = (q * log2_values[1:, None, None]).sum(dim=1)
    return (expected - log2_values[target])[pressed].abs().mean()


def frame_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean per-frame cross-entropy of "is anything pressed", read from the surest pixel.

    Temporal accuracy and the frame gate ask one question per frame: does some pixel's contact
    probability reach a threshold? The pixel cross-entropy barely asks it of a light touch:
    its hundred-odd pressed pixels are a fraction of a percent of the crop, so a model that
    calls them all "no contact" loses little. This term gives every frame one equal vote. A
    frame with contact is pulled to be sure of its surest *pressed* pixel (so the certainty
    lands where the contact is); a frame without is pulled to be unsure of its surest pixel
    anywhere (a phantom costs the frame).

    Args:
        logits: (N, 9, H, W).
        target: (N, H, W) class indices.
    """
    norm = logits.logsumexp(dim=1)
    log_contact = (logits[:, 1:].logsumexp(dim=1) - norm).flatten(1)
    log_empty = (logits[:, 0] - norm).flatten(1)
    pressed = (target > 0).flatten(1)
    has = pressed.any(dim=1)
    surest_pressed = log_contact.masked_fill(~pressed, -torch.inf).amax(dim=1)
    surest_empty = log_empty.amin(dim=1)
    return -torch.where(has, surest_pressed, surest_empty).mean()


FORCE_LOSS_FLOOR_N = 0.5
"""The force (N) added to the true one in :func:`force_loss`'s denominator: a crop without
contact that reads 0.5 N costs what a 0.5 N touch read as 1 N does."""


def force_loss(logits: torch.Tensor, area: torch.Tensor, force: torch.Tensor,
               values_pa: torch.Tensor) -> torch.Tensor:
    """Mean relative error of the force the map integrates to, against the crop's true force.

    The paper's loss scores each pixel's class and never the sum, so a map can be right pixel
    by pixel and still integrate to a force far off (light touches read 1.5-2x high,
    docs/estimation.md). Here each pixel's expected pressure under its class probabilities
    (``values_pa``, class 0 = 0 Pa) times its surface area sums to the crop's force, which is
    pulled to the true one: ``|F - F_true| / (F_true + FORCE_LOSS_FLOOR_N)``, so a frame
    without contact is pulled to read no force, and light and hard presses count alike.

    Args:
        logits: (N, 9, H, W).
        area: (N, H, W) surface area of each pixel (m^2).
        force: (N,) the true force on each crop (N).
        values_pa: (9,) the pressure each class stands for (Pa).
    """
    expected = (logits.softmax(dim=1) * values_pa[None, :, None, None]).sum(dim=1)
    predicted = (expected * area).sum(dim=(1, 2))
    return ((predicted - force).abs() / (force + FORCE_LOSS_FLOOR_N)).mean()


def val_score(res: dict[str, float]) -> float:
    """One number to rank validations by: the mean of Table I's three metrics."""
    return (res["temporal_accuracy"] + res["contact_iou"] + res["volumetric_iou"]) / 3.0


def _check(cfg: TrainConfig) -> None:
    """Refuse loss weights and a validation rule that cannot train."""
    if not (cfg.magnitude_weight >= 0 and math.isfinite(cfg.magnitude_weight)):
        raise InvalidInputError(f"magnitude_weight must be >= 0, got {cfg.magnitude_weight}")
    if not (cfg.frame_weight >= 0 and math.isfinite(cfg.frame_weight)):
        raise InvalidInputError(f"frame_weight must be >= 0, got {cfg.frame_weight}")
    if not (cfg.force_weight >= 0 and math.isfinite(cfg.force_weight)):
        raise InvalidInputError(f"force_weight must be >= 0, got {cfg.force_weight}")
    if not (cfg.hard_weight >= 1 and math.isfinite(cfg.hard_weight)):
        raise InvalidInputError(f"hard_weight must be >= 1, got {cfg.hard_weight}")
    if cfg.val_magnitude not in MAGNITUDES:
        raise InvalidInputError(f"val_magnitude must be one of {', '.join(MAGNITUDES)}, got "
                                f"{cfg.val_magnitude!r}")


def _device(cfg: TrainConfig, distributed: bool, local: int) -> torch.device:
    """Set the CPU threads, join the process group under DDP, and pick this rank's device."""
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    if distributed and not dist.is_initialized():
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        dist.init_process_group(backend=backend)
    if cfg.device:
        device = torch.device(cfg.device)
    elif torch.cuda.is_available():
        device = torch.device("cuda", local if distributed else 0)
    else:
        device = torch.device("cpu")
    if device.type == "cuda":
        torch.cuda.set_device(device)
    return device


def _build(cfg: TrainConfig) -> FPN:
    """The untrained network, with the light variant's input size and fine block overridden."""
    overrides: dict[str, Any] = {}
    if cfg.input_size and cfg.variant == "light":
        overrides["input_size"] = tuple(cfg.input_size)
    if cfg.fine_channels is not None and cfg.variant == "light":
        overrides["fine_channels"] = int(cfg.fine_channels)
    return build_model(cfg.variant, **overrides)


def _datasets(cfg: TrainConfig, model: FPN) -> tuple[PressureCrops, str, PressureCrops | None]:
    """(training crops, gripper, validation crops or None when there is no test split)."""
    train_seqs = _gather_sequences(cfg.data, "train", cfg.gripper)
    if not train_seqs:
        raise InvalidInputError(f"no training sequences under {', '.join(cfg.data)}")
    aug = Augment() if cfg.augment else None
    cams = list(cfg.cameras) if cfg.cameras is not None else None
    train_ds = PressureCrops(train_seqs, model.input_size, cfg.gripper, aug, seed=cfg.seed,
                             patch=tuple(cfg.patch) if cfg.patch else None,  # type: ignore[arg-type]
                             patch_contact=cfg.patch_contact, cameras=cams,
                             forces=cfg.force_weight > 0)
    gripper = cfg.gripper or _infer_gripper(train_ds)
    test_seqs = _gather_sequences(cfg.data, "test", gripper)
    val_ds = eval_dataset(test_seqs, model, gripper, cameras=cams) if test_seqs else None
    return train_ds, gripper, val_ds


def _resume(cfg: TrainConfig, model: FPN, opt: torch.optim.Optimizer,
            last: Path) -> tuple[int, list[dict[str, Any]]]:
    """(first step, history): from ``last`` when resuming and it exists, else (0, [])."""
    if not (cfg.resume and last.is_file()):
        return 0, []
    try:
        state = torch.load(last, map_location="cpu", weights_only=True)
        model.load_state_dict(state["state_dict"])
        opt.load_state_dict(state["optimizer"])
        return int(state["step"]), list(state.get("history", []))
    except (RuntimeError, KeyError) as exc:
        raise CheckpointError(f"cannot resume from {last}: {exc}") from exc


def _item_weights(cfg: TrainConfig, train_ds: PressureCrops,
                  verbose: bool) -> npt.NDArray[np.float64] | None:
    """Per-item batch weights that draw the hard items ``hard_weight`` times as often."""
    if cfg.hard_weight == 1.0:
        return None
    hard = train_ds.hard_items()
    weights: npt.NDArray[np.float64] = np.where(hard, cfg.hard_weight, 1.0)
    if verbose:
        share = float(weights[hard].sum() / weights.sum())
        print(f"hard items: {int(hard.sum())} of {len(hard)}, "
              f"{100 * share:.0f} % of the batches at weight {cfg.hard_weight:g}")
    return weights


@dataclass
class _Loss:
    """The training loss: weighted cross-entropy plus the optional magnitude, frame and force
    terms, keeping each term's recent values for the log."""

    cross_entropy: nn.CrossEntropyLoss
    log2_values: torch.Tensor
    values_pa: torch.Tensor
    magnitude_weight: float
    frame_weight: float
    force_weight: float = 0.0
    recent: dict[str, list[float]] = field(default_factory=dict)

    @classmethod
    def make(cls, cfg: TrainConfig, model: FPN, gripper: str, device: torch.device) -> _Loss:
        """The loss of ``cfg`` for ``gripper``'s pressure classes, on ``device``."""
        weights = torch.ones(model.classes)
        weights[1:] = cfg.nonzero_weight
        values = torch.as_tensor(class_values(gripper), dtype=torch.float32)
        return cls(nn.CrossEntropyLoss(weight=weights.to(device)),
                   torch.log2(values.clamp(min=1.0)).to(device), values.to(device),
                   cfg.magnitude_weight, cfg.frame_weight, cfg.force_weight)

    def __call__(self, logits: torch.Tensor, y: torch.Tensor,
                 area: torch.Tensor | None = None,
                 force: torch.Tensor | None = None) -> torch.Tensor:
        """The loss of a batch; ``area`` and ``force`` (from :class:`PressureCrops` with
        ``forces``) feed the force term."""
        loss: torch.Tensor = self.cross_entropy(logits, y)
        if self.magnitude_weight > 0:
            loss = loss + self.magnitude_weight * self._keep(
                "magnitude_loss", magnitude_loss(logits, y, self.log2_values))
        if self.frame_weight > 0:
            loss = loss + self.frame_weight * self._keep("frame_loss", frame_loss(logits, y))
        if self.force_weight > 0:
            if area is None or force is None:
                raise InvalidInputError("the force loss needs each crop's pixel areas and "
                                        "true force (PressureCrops(..., forces=True))")
            loss = loss + self.force_weight * self._keep(
                "force_loss", force_loss(logits, area, force, self.values_pa))
        return loss

    def _keep(self, name: str, term: torch.Tensor) -> torch.Tensor:
        self.recent[name] = [*self.recent.get(name, [])[-49:], float(term.detach())]
        return term

    def terms(self) -> dict[str, float]:
        """The extra terms' means over the last 10 steps, for the log."""
        return {k: float(np.mean(v[-10:])) for k, v in self.recent.items() if v}


@dataclass
class _Run:
    """One training run on this process: its model and optimiser, and what it saves (rank 0)."""

    cfg: TrainConfig
    model: FPN
    opt: torch.optim.Optimizer
    gripper: str
    out: Path
    main: bool
    device: torch.device
    val_ds: PressureCrops | None
    history: list[dict[str, Any]]
    best_score: float = -1.0

    @property
    def last(self) -> Path:
        """The resumable checkpoint."""
        return self.out / "last.pt"

    def save_last(self, step: int) -> None:
        """Write the resumable checkpoint (model, optimiser, step, history)."""
        if self.main:
            atomic_save(
                {"format": FORMAT, "variant": self.model.variant, "gripper": self.gripper,
                 "config": model_config(self.model), "state_dict": self.model.state_dict(),
                 "optimizer": self.opt.state_dict(), "step": step, "history": self.history,
                 "train_config": json.loads(json.dumps(asdict(self.cfg), default=str))},
                self.last,
            )

    def validate(self, step: int) -> dict[str, float] | None:
        """Validate on the test split, log it, and save ``best.pt`` when it is the best yet."""
        if not self.main or self.val_ds is None or len(self.val_ds) == 0:
            return None
        res = evaluate_model(self.model, self.val_ds, self.gripper,
                             max_frames=self.cfg.val_frames, device=self.device,
                             show_progress=False, magnitude=self.cfg.val_magnitude)
        entry = {"step": step, "val": res}
        self.history.append(entry)
        if val_score(res) > self.best_score:
            self.best_score = val_score(res)
            save_model(self.out / "best.pt", self.model, self.gripper, half=True, step=step,
                       val=res, train_cameras=self.cfg.cameras)
        with open(self.out / "log.jsonl", "a") as f:
            f.write(json.dumps(entry) + "\n")
        return res


@dataclass
class _Progress:
    """The loss so far: the last 50 steps' and the first 3."""

    step: int
    recent: list[float] = field(default_factory=list)
    first: list[float] = field(default_factory=list)

    def add(self, loss: float) -> None:
        """Count one optimiser step of loss ``loss``."""
        self.step += 1
        self.recent = [*self.recent[-49:], loss]
        if len(self.first) < 3:
            self.first.append(loss)


def _loop(run: _Run, net: nn.Module, loader: DataLoader[Any], loss_fn: _Loss, start: int,
          t0: float, distributed: bool) -> _Progress:
    """The optimiser steps from ``start``: log, checkpoint and validate on schedule; stop at
    the step count or the time limit."""
    cfg, opt, device = run.cfg, run.opt, run.device
    log = open(run.out / "log.jsonl", "a") if run.main else None  # noqa: SIM115 - closed below
    bar = progress(total=cfg.steps, initial=start, desc=f"train {run.gripper} {run.model.variant}",
                   unit="step", disable=None if (run.main and cfg.show_progress) else True)
    done = _Progress(start)
    net.train()
    try:
        for batch in loader:
            for group in opt.param_groups:
                group["lr"] = lr_at(done.step, cfg)
            x, y, *extra = (b.to(device, non_blocking=True) for b in batch)
            loss = loss_fn(net(x), y, *extra)
            opt.zero_grad(set_to_none=True)
            loss.backward()  # type: ignore[no-untyped-call]
            opt.step()
            done.add(float(loss.detach()))
            step = done.step
            bar.update(1)
            bar.set_postfix(loss=f"{np.mean(done.recent):.4f}", lr=f"{lr_at(step - 1, cfg):.0e}")
            if log is not None and (step % 10 == 0 or step == cfg.steps):
                entry = {"step": step, "loss": float(np.mean(done.recent[-10:])),
                         "lr": lr_at(step - 1, cfg), "elapsed_s": time.time() - t0,
                         **loss_fn.terms()}
                log.write(json.dumps(entry) + "\n")
                log.flush()
            if cfg.ckpt_every and step % cfg.ckpt_every == 0:
                run.save_last(step)
            if cfg.val_every and step % cfg.val_every == 0 and step < cfg.steps:
                run.validate(step)
            if cfg.time_limit_s is not None and _stop(time.time() - t0 > cfg.time_limit_s,
                                                      distributed, device):
                break
    finally:
        bar.close()
        if log is not None:
            log.close()
    return done


def _finish(run: _Run, train_frames: int, done: _Progress, t0: float) -> dict[str, Any]:
    """Save the last state, validate once more, and write the deployable models and summary."""
    run.save_last(done.step)
    val = run.validate(done.step)
    gripper, model = run.gripper, run.model
    summary: dict[str, Any] = {
        "gripper": gripper, "variant": model.variant, "steps": done.step,
        "train_frames": train_frames, "first_loss": float(np.mean(done.first or [0.0])),
        "final_loss": float(np.mean(done.recent or [0.0])), "elapsed_s": time.time() - t0,
        "val": val, "last": str(run.last),
        "best": _best_entry(run.history, run.out / "best.pt"),
    }
    if run.main:
        deploy = save_model(run.out / "model.pt", model, gripper, half=True, train=summary,
                            train_cameras=run.cfg.cameras)
        summary["model"] = str(deploy)
        if run.cfg.model_out:
            summary["model_out"] = str(
                save_model(run.cfg.model_out, model, gripper, half=True, train=summary,
                           train_cameras=run.cfg.cameras)
            )
        (run.out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def train(cfg: TrainConfig) -> dict[str, Any]:
    """Train; returns the final summary (steps, losses, validation metrics, paths)."""
    _check(cfg)
    world, rank, local = _dist_info()
    distributed = world > 1
    device = _device(cfg, distributed, local)
    out = Path(cfg.out)
    main = rank == 0
    if main:
        out.mkdir(parents=True, exist_ok=True)

    torch.manual_seed(cfg.seed)
    model = _build(cfg)
    train_ds, gripper, val_ds = _datasets(cfg, model)
    if cfg.init and not (cfg.resume and (out / "last.pt").is_file()):
        _init_weights(model, cfg.init)
    model.to(device)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    start, history = _resume(cfg, model, opt, out / "last.pt")
    net: nn.Module = model
    if distributed:
        net = nn.parallel.DistributedDataParallel(
            model, device_ids=[device.index] if device.type == "cuda" else None
        )
    loss_fn = _Loss.make(cfg, model, gripper, device)
    sampler = RandomBatches(len(train_ds), cfg.batch_size, cfg.steps, cfg.seed, rank, start,
                            _item_weights(cfg, train_ds, main and cfg.show_progress))
    loader = DataLoader(train_ds, batch_sampler=sampler, num_workers=cfg.workers,
                        persistent_workers=cfg.workers > 0, pin_memory=device.type == "cuda")
    best = max((val_score(e["val"]) for e in history if "val" in e), default=-1.0)
    run = _Run(cfg, model, opt, gripper, out, main, device, val_ds, history, best)
    t0 = time.time()
    done = _loop(run, net, loader, loss_fn, start, t0, distributed)
    summary = _finish(run, len(train_ds), done, t0)
    if distributed:
        dist.barrier()
        dist.destroy_process_group()
    return summary
