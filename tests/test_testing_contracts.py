"""Every built-in plugin passes its contract (vpec_skills.testing.contracts).

Covered here: the fake and sim drivers; the stretch and stretch4 drivers on their libraries'
doubles (tests/plugins/fake_stretch_body, fake_stretch4_body), which do not move, so the
moving checks skip as on a real robot without --allow-motion; the fake, sim and opencv cameras
(the realsense one needs a device); the fake, oracle and vpecnet estimators (the remote one
needs a server); the colour and fake detectors; the sim and replay sensors (the sensel one
needs a device); the three built-in skills on the fake rig. The sim pieces share one world,
pressed once; the unit checks compare with its true force.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, ClassVar

import cv2
import numpy as np
import pytest
from vpec_fake import FakeWorld, make_context

from vpec_skills.data.sequence import CameraCalibration, SequenceWriter
from vpec_skills.interfaces import (
    Camera,
    ObjectDetector,
    PressureEstimator,
    PressureSensor,
    RobotDriver,
)
from vpec_skills.registry import (
    load_camera,
    load_detector,
    load_driver,
    load_estimator,
    load_sensor,
)
from vpec_skills.skills import GraspSmallObject, MakeContact, Skill, SkillContext, TracePath, square
from vpec_skills.testing.contracts import (
    CameraContract,
    ColourReference,
    DetectorContract,
    DriverContract,
    EstimatorContract,
    SensorContract,
    SkillContract,
)
from vpec_skills.testing.runner import empty_table
from vpec_skills.types import Frame

needs_sim = pytest.mark.skipif(importlib.util.find_spec("mujoco") is None,
                               reason="the sim needs MuJoCo")
SIM_PRESS = 3.0
"""The press (N) the shared sim world holds for the unit checks."""


@pytest.fixture(scope="module")
def sim_rig() -> Iterator[tuple[Any, Camera]]:
    """One sim world pressed to about SIM_PRESS N, and a small camera on it."""
    drv = load_driver("sim", seed=0)
    drv.connect()
    drv.press_until(SIM_PRESS)  # type: ignore[attr-defined]
    with load_camera("sim", driver=drv, view=0, width=160, height=128) as cam:
        yield drv, cam
    drv.close()


# ---------------------------------------------------------------------------------- drivers


class TestFakeDriver(DriverContract):
    @pytest.fixture
    def make_driver(self) -> Callable[[], RobotDriver]:
        return lambda: load_driver("fake")


@needs_sim
class TestSimDriver(DriverContract):
    @pytest.fixture
    def make_driver(self) -> Callable[[], RobotDriver]:
        return lambda: load_driver("sim", seed=0)


DOUBLES = Path(__file__).parent / "plugins"


def _on_double(library: str, monkeypatch: pytest.MonkeyPatch, fleet: Path) -> None:
    """Put the test double of ``library`` (tests/plugins/fake_<library>) first on sys.path,
    with the fleet files stretch_body looks for."""
    for name in [m for m in sys.modules if m == library or m.startswith(f"{library}.")]:
        del sys.modules[name]
    robot = fleet / "stretch-test-0001"
    robot.mkdir(parents=True, exist_ok=True)
    (robot / "stretch_configuration_params.yaml").write_text("robot:\n  model_name: SE3\n")
    (robot / "stretch_user_params.yaml").write_text("{}\n")
    monkeypatch.setenv("HELLO_FLEET_PATH", str(fleet))
    monkeypatch.setenv("HELLO_FLEET_ID", "stretch-test-0001")
    monkeypatch.syspath_prepend(str(DOUBLES / f"fake_{library}"))
    importlib.import_module(f"{library}._fake").reset()


class TestStretchDriverOnItsDouble(DriverContract):
    """The stretch driver on tests/plugins/fake_stretch_body, a double that records calls and
    does not move: the checks that need motion skip (on a Stretch, run ``vpec check-plugin
    drivers stretch --allow-motion``)."""

    real_robot = True
    driver_name: ClassVar[str] = "stretch"
    library: ClassVar[str] = "stretch_body"

    @pytest.fixture
    def make_driver(
        self, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
    ) -> Iterator[Callable[[], RobotDriver]]:
        _on_double(self.library, monkeypatch, tmp_path)
        yield lambda: load_driver(self.driver_name)
        for name in [m for m in sys.modules if m.startswith(self.library)]:
            del sys.modules[name]


class TestStretch4DriverOnItsDouble(TestStretchDriverOnItsDouble):
    """The stretch4 driver on tests/plugins/fake_stretch4_body."""

    driver_name = "stretch4"
    library = "stretch4_body"


# ---------------------------------------------------------------------------------- cameras


class TestFakeCamera(CameraContract):
    colour_reference = ColourReference(pixel=(90, 60), rgb=(200, 40, 40))

    @pytest.fixture
    def camera(self) -> Iterator[Camera]:
        drv = load_driver("fake")
        with load_camera("fake", driver=drv) as cam:
            yield cam


@needs_sim
class TestSimCamera(CameraContract):
    @pytest.fixture
    def camera(self, sim_rig: tuple[Any, Camera]) -> Camera:
        return sim_rig[1]


RED_BGR = (40, 40, 200)


@pytest.fixture(scope="module")
def red_video(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 64 x 48 clip of six red frames, written by OpenCV (BGR)."""
    p = tmp_path_factory.mktemp("video") / "red.avi"
    w = cv2.VideoWriter(str(p), cv2.VideoWriter.fourcc(*"MJPG"), 10, (64, 48))
    for _ in range(6):
        w.write(np.full((48, 64, 3), RED_BGR, np.uint8))
    w.release()
    return p


class TestOpenCVCamera(CameraContract):
    colour_reference = ColourReference(pixel=(32, 24), rgb=(200, 40, 40))

    @pytest.fixture
    def camera(self, red_video: Path) -> Iterator[Camera]:
        with load_camera("opencv", source=str(red_video)) as cam:
            yield cam


# ------------------------------------------------------------------------------- estimators


class TestFakeEstimator(EstimatorContract):
    @pytest.fixture
    def world(self) -> FakeWorld:
        return FakeWorld(lift=0.29)

    @pytest.fixture
    def estimator(self, world: FakeWorld) -> PressureEstimator:
        return load_estimator("fake", world=world)

    @pytest.fixture
    def frames(self, world: FakeWorld) -> list[Frame]:
        cam = load_camera("fake", world=world)
        return [cam.read() for _ in range(3)]

    @pytest.fixture
    def reference_press(self, world: FakeWorld, frames: list[Frame]) -> tuple[Frame, float]:
        return frames[-1], world.force()


@needs_sim
class TestOracleEstimator(EstimatorContract):
    @pytest.fixture
    def estimator(self, sim_rig: tuple[Any, Camera]) -> PressureEstimator:
        return load_estimator("oracle", driver=sim_rig[0])

    @pytest.fixture
    def frames(self, sim_rig: tuple[Any, Camera]) -> list[Frame]:
        return [sim_rig[1].read() for _ in range(2)]

    @pytest.fixture
    def reference_press(
        self, sim_rig: tuple[Any, Camera], frames: list[Frame]
    ) -> tuple[Frame, float]:
        return frames[-1], sim_rig[0].ground_truth().force


@needs_sim
class TestVpecNetEstimator(TestOracleEstimator):
    @pytest.fixture(scope="class")
    @classmethod
    def estimator(cls) -> Iterator[PressureEstimator]:  # type: ignore[override]
        with load_estimator("vpecnet") as est:
            yield est


# -------------------------------------------------------------------------------- detectors

HOM = np.array([[1000.0, 0, 0], [0, 1000.0, 0], [0, 0, 1.0]])
PENNY_RGB = (184, 115, 51)


class TestColorDetector(DetectorContract):
    @pytest.fixture
    def detector(self) -> ObjectDetector:
        return load_detector("color", preset="penny")

    @pytest.fixture
    def object_frame(self) -> Frame:
        """Two penny-coloured discs at 1 px/mm: one penny-sized, one smaller."""
        img = np.full((200, 300, 3), 235, np.uint8)
        cv2.circle(img, (80, 100), 9, PENNY_RGB, -1)
        cv2.circle(img, (220, 60), 7, PENNY_RGB, -1)
        return Frame(img, 0.0, homography=HOM)

    @pytest.fixture
    def empty_frame(self) -> Frame:
        return Frame(np.full((200, 300, 3), 235, np.uint8), 0.0, homography=HOM)


class TestFakeDetector(DetectorContract):
    @pytest.fixture
    def rig(self) -> tuple[ObjectDetector, Frame]:
        drv = load_driver("fake")
        return load_detector("fake", driver=drv), load_camera("fake", driver=drv).read()

    @pytest.fixture
    def detector(self, rig: tuple[ObjectDetector, Frame]) -> ObjectDetector:
        return rig[0]

    @pytest.fixture
    def object_frame(self, rig: tuple[ObjectDetector, Frame]) -> Frame:
        return rig[1]

    @pytest.fixture
    def empty_frame(self, rig: tuple[ObjectDetector, Frame]) -> Frame:
        return empty_table(rig[1])


# ---------------------------------------------------------------------------------- sensors


@needs_sim
class TestSimSensor(SensorContract):
    @pytest.fixture
    def sensor(self, sim_rig: tuple[Any, Camera]) -> Iterator[PressureSensor]:
        with load_sensor("sim", driver=sim_rig[0]) as s:
            yield s

    @pytest.fixture
    def reference_force(self, sim_rig: tuple[Any, Camera]) -> float:
        return float(sim_rig[0].ground_truth().force)


class TestReplaySensor(SensorContract):
    @pytest.fixture
    def sensor(self, tmp_path: Path) -> Iterator[PressureSensor]:
        cal = CameraCalibration(K=np.diag([50.0, 50.0, 1.0]), homography=HOM, width=8, height=6)
        with SequenceWriter(tmp_path / "s", [cal], gripper="tendon") as w:
            for i in range(3):
                p = np.zeros((105, 185))
                p[50, 90] = 2.0 * (i + 1)
                w.add([np.zeros((6, 8, 3), np.uint8)], p, 1.0 + 0.1 * i)
        with load_sensor("replay", path=tmp_path / "s") as s:
            yield s


# ----------------------------------------------------------------------------------- skills


class _OnTheFakeRig(SkillContract):
    skill: ClassVar[type[Skill[Any]]]
    params: ClassVar[dict[str, Any]] = {}
    world: ClassVar[dict[str, Any]] = {}

    @pytest.fixture
    def make_skill(self) -> Callable[..., Skill[Any]]:
        return lambda **kw: self.skill(**{**self.params, **kw})

    @pytest.fixture
    def skill_context(self) -> SkillContext:
        return make_context(**self.world)[2]


class TestMakeContact(_OnTheFakeRig):
    skill = MakeContact
    params: ClassVar[dict[str, Any]] = {"target_force": 2.0}


class TestTracePath(_OnTheFakeRig):
    skill = TracePath
    params: ClassVar[dict[str, Any]] = {"waypoints": square(0.02), "units": "m", "force": 2.0,
              "jacobian": ((1000.0, 0.0), (0.0, 1000.0))}
    world: ClassVar[dict[str, Any]] = {"object_xy": None}


class TestGraspSmallObject(_OnTheFakeRig):
    skill = GraspSmallObject
    params: ClassVar[dict[str, Any]] = {"force": 2.0, "radius": 3.0, "lift_height": 0.03,
                                        "hold_time": 0.5}
