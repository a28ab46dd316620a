"""Helpers for tests that signal or kill a real ``vpec`` process part-way (not a test module)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import zlib
from pathlib import Path
from typing import Any


def spawn_vpec(*args: str) -> subprocess.Popen[bytes]:
    """Start ``vpec ARGS...`` as its own process group, output captured."""
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        [sys.executable, "-m", "vpec_skills.cli.main", *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, start_new_session=True,
    )


def lines_in(path: Path) -> int:
    """Whole lines in a file so far (0 while it does not exist)."""
    try:
        return path.read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


def whole_records(path: Path) -> list[dict[str, Any]]:
    """The records of a journal's whole lines as it stands now (a torn last line left out)."""
    data = path.read_bytes()
    return [json.loads(line) for line in data[: data.rfind(b"\n") + 1].splitlines()]


def assert_frames_kept(seq: Path, records: list[dict[str, Any]]) -> None:
    """Each journalled frame is in the closed sequence ``seq``, with the very files it named."""
    meta = json.loads((seq / "metadata.json").read_text())
    assert meta["num_frames"] >= len(records), (meta["num_frames"], len(records))
    assert meta["timesteps"][: len(records)] == [r["timestamp"] for r in records]
    for r in records:
        for rel, (size, crc) in r["files"].items():
            data = (seq / rel).read_bytes()
            assert (len(data), zlib.crc32(data)) == (size, crc), f"frame {r['t']}: {rel}"
    for folder in ("camera_0", "force"):
        stems = sorted(int(p.name.split(".")[0]) for p in (seq / folder).iterdir())
        assert stems == list(range(meta["num_frames"])), f"{folder} holds files of no frame"


def wait_for_lines(proc: subprocess.Popen[bytes], path: Path, n: int,
                   limit_s: float = 180.0) -> int:
    """Wait until ``path`` holds ``n`` whole lines; fail if the process ends first."""
    end = time.monotonic() + limit_s
    while time.monotonic() < end:
        got = lines_in(path)
        if got >= n:
            return got
        if proc.poll() is not None:
            _, err = proc.communicate()
            raise AssertionError(f"vpec ended ({proc.returncode}) before {n} lines in {path}: "
                                 f"{err.decode()[-2000:]}")
        time.sleep(0.02)
    proc.kill()
    raise AssertionError(f"{path} did not reach {n} lines within {limit_s} s")


def finish(proc: subprocess.Popen[bytes], limit_s: float = 120.0) -> tuple[int, str, str]:
    """Wait for the process; its exit code, stdout and stderr."""
    out, err = proc.communicate(timeout=limit_s)
    return proc.returncode, out.decode(), err.decode()
