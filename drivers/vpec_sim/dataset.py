"""The ``sim`` data set source: fresh labelled sequences recorded by the capture campaign.

Registered in the ``vpec_skills.datasets`` namespace, so an estimator plugin can evaluate on
fresh simulated frames (``vpec evaluate`` with no ``--data``) without importing the simulator.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from vpec_skills.interfaces import DatasetSource


class SimDataset(DatasetSource):
    """Fresh held-out sequences recorded by the simulated capture campaign."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """The campaign's look flags: ``--approach-m``, ``--hover-m``, ``--surface``,
        ``--poses``, ``--imaging``."""
        from vpec_sim.campaign import add_look_flags

        add_look_flags(parser)

    def given_flags(self, args: argparse.Namespace) -> list[str]:
        """The look flags given on the command line."""
        from vpec_sim.campaign import given_look_flags

        return given_look_flags(args)

    def options(self, args: argparse.Namespace) -> dict[str, Any]:
        """The campaign's look keywords from the flags, defaults filled in."""
        from vpec_sim.campaign import look_kwargs

        return look_kwargs(args)

    def view_options(self, views: str, args: argparse.Namespace) -> dict[str, Any]:
        """``unseen``: the reserved camera poses and table looks of :mod:`vpec_sim.views`, with
        mixed USB and RealSense imaging (:data:`vpec_sim.campaign.UNSEEN`)."""
        from vpec_sim.campaign import view_kwargs

        return view_kwargs(views, args)

    def record(
        self,
        gripper: str,
        root: Path,
        *,
        sequences: int,
        frames: int,
        stride: int,
        cameras: int,
        image_size: tuple[int, int],
        seed: int,
        workers: int = 1,
        **options: Any,
    ) -> Path:
        """Run a campaign of ``sequences`` sequences, all in the test split, into ``root``.

        ``options`` are :class:`~vpec_sim.campaign.CampaignConfig`'s look settings
        (``approach_m``, ``hover_m``, ``surface``, ``poses``, ``imaging``).
        """
        from vpec_sim.campaign import CampaignConfig, run_campaign

        cfg = CampaignConfig(out=str(root), grippers=[gripper], sequences=sequences,
                             frames=frames, stride=stride, cameras=cameras,
                             width=int(image_size[0]), height=int(image_size[1]),
                             workers=workers, seed=seed, test_fraction=1.0, show_progress=False,
                             **options)
        run_campaign(cfg)
        return root
