"""Helpers for tests that signal or kill a real ``vpec`` process part-way (not a test module)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path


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
