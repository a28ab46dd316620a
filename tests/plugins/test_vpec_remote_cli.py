"""``vpec serve estimator`` in its own process: a skill runs through it, and killing it mid-skill
stops the robot with a typed result."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator

import pytest

from vpec_skills.cli.main import main
from vpec_skills.registry import load_camera, load_driver, load_estimator
from vpec_skills.skills import MakeContact, Reason, SkillContext, Status


@pytest.fixture
def server() -> Iterator[tuple[subprocess.Popen[str], str]]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "vpec_skills.cli.main", "serve", "estimator",
         "--estimator", "fake", "--bind", "tcp://127.0.0.1:*"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stderr is not None
    line = proc.stdout.readline()
    assert line.startswith("serving fake on tcp://127.0.0.1:"), line + proc.stderr.read()
    try:
        yield proc, line.split(" on ", 1)[1].strip()
    finally:
        if proc.poll() is None:
            proc.terminate()
        proc.communicate(timeout=30)


def _context(address: str, encoding: str) -> SkillContext:
    drv = load_driver("fake", show_pressure=True, object_xy=None)
    cam = load_camera("fake", driver=drv)
    est = load_estimator("remote", address=address, timeout=2.0, encoding=encoding)
    return SkillContext(drv, cam, est)


@pytest.mark.parametrize("encoding", ["raw", "jpeg"])
def test_make_contact_through_a_served_estimator(
        server: tuple[subprocess.Popen[str], str], encoding: str) -> None:
    ctx = _context(server[1], encoding)
    with ctx.estimator:
        r = MakeContact(target_force=2.0).run(ctx)
    assert r.succeeded, r.message
    assert ctx.driver.world.force() == pytest.approx(2.0, abs=0.5)  # type: ignore[attr-defined]


def test_killing_the_server_mid_skill_stops_the_robot(
        server: tuple[subprocess.Popen[str], str]) -> None:
    proc, address = server
    ctx = _context(address, "raw")
    world = ctx.driver.world  # type: ignore[attr-defined]
    skill = MakeContact(target_force=2.0)
    with ctx.estimator:
        skill.start(ctx)
        for _ in range(10):
            skill.tick()
        assert skill.status is Status.RUNNING
        proc.kill()
        proc.wait(timeout=30)
        while skill.status is Status.RUNNING:
            skill.tick()
    assert skill.result is not None
    assert skill.result.reason is Reason.STALE_ESTIMATE, skill.result.message
    assert world.stops >= 1
    assert world.force() < 8.0


def test_serving_remote_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["serve", "estimator", "--estimator", "remote", "--bind", "tcp://127.0.0.1:*"])
    assert code == 1
    assert "only forward frames" in capsys.readouterr().err
