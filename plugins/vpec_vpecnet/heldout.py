"""Fresh held-out simulated frames: what `vpec evaluate` and CI check a model on.

The frames come from a data set source plugin (:class:`vpec_skills.interfaces.DatasetSource`,
the ``sim`` one by default), so this package never imports the simulator. The draw is one full
cycle of the simulated campaign's plan: 24 sequences, so every action meets every force level
and both speeds, under all three lightings, each seen by the rig's four cameras, on a seed no
training campaign uses. A handful of time steps per sequence, spread over its first three
seconds, keeps it at a few hundred frames. A smaller draw (the first four sequences, say) holds
one force level per action and one lighting, and its figures swing by tens of points with
which sequences it happened to draw.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from vpec_skills.errors import InvalidInputError, PluginError
from vpec_skills.interfaces import DatasetSource
from vpec_skills.registry import load_dataset

FRESH_SEED = 90_001
"""Seed of the fresh frames: no training campaign uses it."""
FRESH_SEQUENCES = 24
"""Sequences per gripper: the campaign plan's cycle (4 actions x 3 force levels x 2 speeds)."""
FRESH_CAMERAS = 4
"""Every camera of the rig, as the paper's held-out set."""
FRESH_FRAMES = 480
"""Frames per gripper: 5 time steps of each sequence from each camera."""
FRESH_IMAGE_SIZE = (960, 768)
"""Camera image (width, height) of the fresh frames: the test-time crop then spans 618-733
camera pixels across (seed 80011's cameras), more than any light input reads (at the
campaign's default 480 x 384 it spans 309-366, under a 400 x 320 input; the paper's cameras
recorded 1920 x 1080)."""
SOURCE = "sim"
"""The data set source plugin fresh frames come from."""
SPAN_TICKS = 90
"""Control ticks (30 Hz) the time steps of a sequence spread over: 3 s, a campaign's default
30 time steps at a stride of 3."""
MIN_STRIDE = 3
"""The campaign's own stride (10 Hz); time steps are never closer than that."""


def fresh_layout(frames: int, sequences: int) -> tuple[int, int]:
    """(time steps per sequence, stride in ticks) that give about ``frames`` frames from
    ``sequences`` sequences and four cameras, spread over :data:`SPAN_TICKS`."""
    if frames < 1:
        raise InvalidInputError(f"frames must be at least 1, got {frames}")
    if sequences < 1:
        raise InvalidInputError(f"sequences must be at least 1, got {sequences}")
    per = max(1, -(-frames // (FRESH_CAMERAS * sequences)))
    return per, spread_stride(per)


def spread_stride(steps: int) -> int:
    """The stride (ticks) that spreads ``steps`` time steps over :data:`SPAN_TICKS`."""
    return max(MIN_STRIDE, SPAN_TICKS // steps)


def dataset_source(name: str = SOURCE) -> DatasetSource:
    """The data set source plugin ``name``; :class:`InvalidInputError` when none is installed."""
    try:
        return load_dataset(name)
    except PluginError as exc:
        raise InvalidInputError(
            f"fresh held-out frames need the {name!r} data set source plugin (vpec_skills."
            f"datasets; the simulator's is 'sim'): {exc}; pass --data instead"
        ) from exc


def fresh_heldout(
    gripper: str,
    root: Path,
    sequences: int = FRESH_SEQUENCES,
    frames: int | None = None,
    seed: int = FRESH_SEED,
    stride: int | None = None,
    workers: int = 1,
    image_size: tuple[int, int] = FRESH_IMAGE_SIZE,
    source: str = SOURCE,
    **look: Any,
) -> Path:
    """Simulate held-out sequences under ``root`` (all of them in the test split).

    Args:
        gripper: whose sequences.
        root: output folder.
        sequences: sequences to record.
        frames: time steps per sequence (default: :func:`fresh_layout`'s for
            :data:`FRESH_FRAMES`).
        seed: the campaign seed.
        stride: control ticks between time steps (default: ``frames`` spread over
            :data:`SPAN_TICKS`).
        workers: parallel recording processes.
        image_size: the cameras' image (width, height).
        source: the data set source plugin.
        look: the source's own settings (the sim's heights and surface: ``approach_m``,
            ``hover_m``, ``surface``).

    Returns:
        ``root``.
    """
    src = dataset_source(source)
    if frames is None:
        frames = fresh_layout(FRESH_FRAMES, sequences)[0]
    if stride is None:
        stride = spread_stride(frames)
    return src.record(gripper, root, sequences=sequences, frames=frames, stride=stride,
                      cameras=FRESH_CAMERAS, image_size=(int(image_size[0]), int(image_size[1])),
                      seed=seed, workers=workers, **look)
