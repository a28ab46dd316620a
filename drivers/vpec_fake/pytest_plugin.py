"""pytest fixtures for testing planners and plugins on the ``fake`` rig (and the sim).

Installed with vpec-skills as a ``pytest11`` plugin, so any test run in an environment that has
vpec-skills gets them without a conftest:

- ``vpec_fake_context``: a :class:`~vpec_skills.skills.SkillContext` on the fake rig (driver,
  camera, estimator and detector loaded by name through the registry), closed after the test.
  ``@pytest.mark.vpec_fake(stiffness=300.0, object_xy=None)`` sets the world's fields.
- ``vpec_fake_world``: that context's :class:`~vpec_fake.world.FakeWorld`, to script events
  (``world.tip_length = 0.0`` lifts the table away).
- ``vpec_sim_context``: the same on the MuJoCo sim (``tendon_table`` scene, oracle
  estimator); the test is skipped where the ``[sim]`` extra is not installed.
"""

from __future__ import annotations

import contextlib
import importlib.util
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    from vpec_fake.world import FakeWorld
    from vpec_skills.skills.context import SkillContext


def pytest_configure(config: pytest.Config) -> None:
    """Declare the ``vpec_fake`` marker."""
    config.addinivalue_line(
        "markers", "vpec_fake(**fields): FakeWorld fields for the vpec_fake_context fixture"
    )


def _world_options(request: pytest.FixtureRequest) -> dict[str, Any]:
    marker = request.node.get_closest_marker("vpec_fake")
    return dict(marker.kwargs) if marker is not None else {}


@pytest.fixture
def vpec_fake_context(request: pytest.FixtureRequest) -> Iterator[SkillContext]:
    """A SkillContext on the fake rig, with the fake object detector."""
    from vpec_skills.registry import load_camera, load_detector, load_driver, load_estimator
    from vpec_skills.skills.context import SkillContext

    with contextlib.ExitStack() as stack:
        drv = stack.enter_context(load_driver("fake", **_world_options(request)))
        cam = stack.enter_context(load_camera("fake", driver=drv))
        est = stack.enter_context(load_estimator("fake", driver=drv))
        det = stack.enter_context(load_detector("fake", driver=drv))
        yield SkillContext(drv, cam, est, det)


@pytest.fixture
def vpec_fake_world(vpec_fake_context: SkillContext) -> FakeWorld:
    """The FakeWorld under ``vpec_fake_context``."""
    world: FakeWorld = vpec_fake_context.driver.world  # type: ignore[attr-defined]
    return world


@pytest.fixture
def vpec_sim_context() -> Iterator[SkillContext]:
    """A SkillContext on the MuJoCo sim (tendon gripper over a table, oracle estimator)."""
    if importlib.util.find_spec("mujoco") is None:
        pytest.skip("the sim needs MuJoCo: pip install 'vpec-skills[sim]'")
    from vpec_skills.registry import load_camera, load_driver, load_estimator
    from vpec_skills.skills.context import SkillContext

    with contextlib.ExitStack() as stack:
        drv = stack.enter_context(load_driver("sim", scene="tendon_table", seed=0))
        cam = stack.enter_context(load_camera("sim", driver=drv, view=0, width=160, height=128))
        est = stack.enter_context(load_estimator("oracle", driver=drv, camera=cam))
        yield SkillContext(drv, cam, est)
