"""The pytest11 fixtures, and the example planner test in docs/testing.md, run as a user would."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from vpec_fake.world import FakeWorld

from vpec_skills.skills import MakeContact, SkillContext
from vpec_skills.types import apply_homography

pytest_plugins = ["pytester"]

DOC = Path(__file__).resolve().parents[2] / "docs" / "testing.md"


def _example() -> str:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)
    assert blocks, "docs/testing.md has no python example"
    return str(blocks[0])


def test_docs_example_passes_in_a_fresh_pytest(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(test_my_plan=_example())
    result = pytester.runpytest_subprocess("-q", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=2)


def test_a_failing_planner_test_fails(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(test_bad="""
from vpec_skills.skills import MakeContact

def test_too_strong(vpec_fake_context):
    assert MakeContact(target_force=2.0).run(vpec_fake_context).metrics["force"] > 5.0
""")
    result = pytester.runpytest_subprocess("-q", "-p", "no:cacheprovider")
    result.assert_outcomes(failed=1)


def test_context_is_on_the_fake_rig(vpec_fake_context: SkillContext,
                                    vpec_fake_world: FakeWorld) -> None:
    ctx, world = vpec_fake_context, vpec_fake_world
    assert ctx.driver.world is world  # type: ignore[attr-defined]
    assert ctx.detector is not None and world.object_xy is not None
    frame = ctx.camera.read()
    (found,) = ctx.detector.detect(frame)
    assert frame.homography is not None
    where = apply_homography(frame.homography, np.array([world.object_xy]))[0]
    assert found.label == "penny" and found.centroid == pytest.approx(tuple(where), abs=1.0)
    assert MakeContact(target_force=2.0).run(vpec_fake_context).succeeded
    assert vpec_fake_world.force() == pytest.approx(2.0, abs=0.5)


@pytest.mark.vpec_fake(stiffness=250.0, object_xy=None)
def test_marker_sets_world_fields(vpec_fake_world: FakeWorld) -> None:
    assert vpec_fake_world.stiffness == 250.0
    assert vpec_fake_world.object_xy is None


def test_fixture_closes_the_driver(pytester: pytest.Pytester) -> None:
    pytester.makepyfile(test_close="""
STOPS = []

def test_a(vpec_fake_world):
    STOPS.append(vpec_fake_world)

def test_b():
    assert STOPS[0].stops == 1
""")
    result = pytester.runpytest_subprocess("-q", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=2)


def test_sim_context_runs_or_skips(vpec_sim_context: SkillContext) -> None:
    """The sim fixture: the tendon gripper above the table, seen at 160 x 128 px, the oracle
    reading no force before a touch, and one step moving the world by one frame."""
    ctx = vpec_sim_context
    first, second = ctx.step(), ctx.step()
    assert first.frame.image.shape == (128, 160, 3) and first.frame.homography is not None
    assert type(ctx.estimator).__name__ == "OracleEstimator"
    assert ctx.driver.world.info.gripper == "tendon"  # type: ignore[attr-defined]
    assert second.t > first.t
    assert second.truth is not None and second.truth.force == 0.0
    assert second.pressure is not None and float(second.pressure.pressure.max()) == 0.0
