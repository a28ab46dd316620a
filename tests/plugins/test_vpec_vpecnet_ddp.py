"""`vpec train` under DistributedDataParallel: two CPU ranks (gloo on loopback) train together."""

from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest
import torch
from torch.multiprocessing.spawn import spawn
from vpecnet_synthetic import make_sequences


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _rank(rank: int, world: int, port: int, data: str, out: str) -> None:
    os.environ.update({"RANK": str(rank), "LOCAL_RANK": str(rank), "WORLD_SIZE": str(world),
                       "MASTER_ADDR": "127.0.0.1", "MASTER_PORT": str(port)})
    from vpec_vpecnet.train import TrainConfig, train

    train(TrainConfig(data=[data], out=out, steps=4, batch_size=2, input_size=(64, 48),
                      val_every=0, val_frames=4, ckpt_every=2, threads=1, device="cpu",
                      show_progress=False))


@pytest.mark.slow
def test_two_ranks_train_and_rank0_saves(tmp_path: Path) -> None:
    data = make_sequences(tmp_path / "data", n=2, frames=3)
    out = tmp_path / "run"
    spawn(_rank, args=(2, _free_port(), str(data), str(out)), nprocs=2,  # type: ignore[no-untyped-call]
          join=True)
    state = torch.load(out / "last.pt", weights_only=True)
    assert state["step"] == 4
    assert (out / "model.pt").is_file() and (out / "summary.json").is_file()
