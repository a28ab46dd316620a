"""The fused force sense: lift travel and effort say how hard, the camera whether and where."""

from __future__ import annotations

import math
import warnings

import pytest
from vpec_fake import FakeDriver

from vpec_skills.compliance import Compliance
from vpec_skills.errors import InvalidInputError
from vpec_skills.fusion import ForceFusion, FusionConfig, check_sense
from vpec_skills.skills.context import make_fusion
from vpec_skills.types import PressureState, RobotState

K = 2000.0
FULL = 45.0
TABLE = 0.94


class Rig:
    """A lift coming down on a spring at ``speed``, with a Stretch-like effort (commanded
    current with Coulomb friction that holds while the lift stands, through a 2 Hz filter) and
    a camera that under-reads by ``vision_scale`` and sees nothing under ``vision_from`` N."""

    def __init__(self, speed: float = 0.002, friction: float = 3.0,
                 vision_scale: float = 0.3, vision_from: float = 1.5) -> None:
        self.z = TABLE + 0.01
        self.speed, self.friction = speed, friction
        self.vision_scale, self.vision_from = vision_scale, vision_from
        self.t = 0.0
        self.effort = 0.0
        self.held = 0.0

    def force(self) -> float:
        return max(0.0, K * (TABLE - self.z))

    def step(self, dz: float, dt: float = 1 / 30) -> tuple[PressureState, RobotState]:
        self.t += dt
        self.z += dz
        if dz:
            self.held = -self.friction if dz < 0 else self.friction
        target = (-self.force() + self.held) / FULL
        self.effort += (target - self.effort) * min(1.0, dt / 0.08)
        f = self.force()
        seen = f > self.vision_from
        visual = PressureState(timestamp=self.t, force=self.vision_scale * f if seen else 0.0,
                               force_rate=0.0, raw_force=self.vision_scale * f if seen else 0.0,
                               contact=seen)
        robot = RobotState(timestamp=self.t, positions={"lift": self.z, "gripper": 0.04},
                           efforts={"lift": self.effort})
        return visual, robot


def _fusion(sense: str = "fused") -> ForceFusion:
    return ForceFusion(Compliance(stiffness=K), sense, lift_full_effort=FULL)


def test_the_fused_force_follows_the_press_where_the_camera_under_reads() -> None:
    rig, fus = Rig(), _fusion()
    worst_fused, worst_vision = 0.0, 0.0
    for _ in range(220):
        dz = -rig.speed / 30 if rig.force() < 5.0 else 0.0
        visual, robot = rig.step(dz)
        st = fus.update(visual, robot)
        if st.contact:
            worst_fused = max(worst_fused, abs(st.force - rig.force()))
            worst_vision = max(worst_vision, abs(visual.force - rig.force()))
    assert fus.touching
    assert worst_vision > 2.0
    assert worst_fused < 0.5
    assert st.sense == "fused" and math.isfinite(st.force_std)


def test_first_contact_is_felt_before_the_camera_sees_it() -> None:
    rig, fus = Rig(vision_from=3.0), _fusion()
    touched_at = None
    for _ in range(400):
        visual, robot = rig.step(-rig.speed / 30)
        st = fus.update(visual, robot)
        if st.contact:
            touched_at = rig.force()
            break
    assert touched_at is not None and touched_at < 1.5


def test_starting_to_move_is_no_touch() -> None:
    rig, fus = Rig(), _fusion()
    for _ in range(20):
        fus.update(*rig.step(0.0))
    for _ in range(60):
        st = fus.update(*rig.step(-rig.speed / 30))
        assert rig.force() > 0.0 or not st.contact


def test_the_vision_sense_passes_the_visual_state_through() -> None:
    rig, fus = Rig(), _fusion("vision")
    visual, robot = rig.step(0.0)
    assert fus.update(visual, robot) is visual


def test_the_mechanics_sense_ignores_the_camera() -> None:
    rig, fus = Rig(vision_scale=5.0, vision_from=0.0), _fusion("mechanics")
    for _ in range(300):
        dz = -rig.speed / 30 if rig.force() < 4.0 else 0.0
        st = fus.update(*rig.step(dz))
    assert abs(st.force - rig.force()) < 0.6


def test_leaving_the_surface_ends_the_contact_and_remembers_its_height() -> None:
    rig, fus = Rig(), _fusion()
    for _ in range(200):
        fus.update(*rig.step(-rig.speed / 30 if rig.force() < 3.0 else 0.0))
    for _ in range(30):
        st = fus.update(*rig.step(0.0005))
    assert not st.contact and st.force == 0.0
    assert fus.surface == pytest.approx(TABLE, abs=0.0005)


class _Ledge(Rig):
    """A Rig whose surface can drop (a fingertip carried off an object's top to the table)."""

    table = TABLE

    def force(self) -> float:
        return max(0.0, K * (self.table - self.z))


def _first_touch_after_a_ledge(forget: bool) -> float:
    """The true force at the first contact on the table 13 mm below a remembered top."""
    rig, fus = _Ledge(), _fusion()
    for _ in range(200):
        fus.update(*rig.step(-rig.speed / 30 if rig.force() < 3.0 else 0.0))
    for _ in range(40):
        fus.update(*rig.step(0.0005))
    assert fus.surface == pytest.approx(TABLE, abs=0.0005)
    rig.table = TABLE - 0.013
    if forget:
        fus.forget_surface()
    for _ in range(2000):
        st = fus.update(*rig.step(-rig.speed / 30))
        if st.contact:
            return rig.force()
    raise AssertionError("no touch")


def test_a_remembered_surface_counts_a_touch_in_the_air_unless_forgotten() -> None:
    assert _first_touch_after_a_ledge(forget=False) == 0.0
    assert 0.0 < _first_touch_after_a_ledge(forget=True) < 1.5


def test_a_driver_without_a_compliance_gets_the_vision_sense_with_a_warning() -> None:
    drv = FakeDriver()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert make_fusion(drv, "fused") is None
    assert any("vision-only" in str(w.message) for w in caught)
    with pytest.raises(InvalidInputError, match="mechanics sense needs"):
        make_fusion(drv, "mechanics")


def test_bad_senses_and_settings_are_clear_errors() -> None:
    with pytest.raises(InvalidInputError, match="unknown sense"):
        check_sense("touch")
    with pytest.raises(InvalidInputError, match="must be positive"):
        FusionConfig(vision_std=0.0)
    fus = _fusion()
    visual = PressureState(timestamp=0.0, force=0.0, force_rate=0.0, raw_force=0.0,
                           contact=False)
    with pytest.raises(InvalidInputError, match="lift's position"):
        fus.update(visual, RobotState(timestamp=0.0, positions={}, efforts={}))


COUPLING = 27.0
SPLAY = 0.012


class BendRig(Rig):
    """The base rig's spring and lift, plus a gripper whose effort moves as the pressed
    fingers splay (``SPLAY`` per newton of the spring's press) and as it closes on tips
    held in place (its aperture falling 0.1 m per unit of effort); closing adds ``COUPLING`` N
    of press per unit of that effort, at a lift whose effort, held by its friction, does not
    change."""

    def __init__(self) -> None:
        super().__init__(vision_scale=1.0, vision_from=0.3)
        self.closing = 0.0

    def force(self) -> float:
        return super().force() + (COUPLING * self.closing if super().force() > 0 else 0.0)

    def step(self, dz: float, dt: float = 1 / 30) -> tuple[PressureState, RobotState]:
        effort = self.effort
        visual, robot = super().step(dz, dt)
        if not dz and self.closing:
            self.effort = effort
        grip = -SPLAY * super().force() - self.closing
        positions = {**robot.positions, "gripper": 0.04 - 0.1 * self.closing}
        robot = RobotState(timestamp=robot.timestamp, positions=positions,
                           efforts={"lift": self.effort, "gripper": grip})
        return visual, robot


def _press_then_close(comp: Compliance, sense: str) -> tuple[float, float, float]:
    """Press to 3 N, close 0.2 of effort on the held tips at a standing lift; the worst error
    while pressing, the fused and the true force at the end."""
    rig = BendRig()
    fus = ForceFusion(comp, sense, lift_full_effort=FULL)
    worst = 0.0
    for _ in range(200):
        st = fus.update(*rig.step(-rig.speed / 30 if rig.force() < 3.0 else 0.0))
        if st.contact:
            worst = max(worst, abs(st.force - rig.force()))
    for _ in range(40):
        rig.closing = min(0.2, rig.closing + 0.01)
        st = fus.update(*rig.step(0.0))
    return worst, st.force, rig.force()


def test_closing_on_held_tips_presses_harder_and_the_grip_coupling_reads_it() -> None:
    comp = Compliance(stiffness=K, grip_coupling=COUPLING, grip_press_effort=SPLAY)
    worst, fused, true = _press_then_close(comp, "mechanics")
    assert true == pytest.approx(3.0 + COUPLING * 0.2, abs=0.3)
    assert worst < 0.5
    assert abs(fused - true) < 1.0
    _, blind, _ = _press_then_close(Compliance(stiffness=K), "mechanics")
    assert true - blind > 4.0


def test_a_drag_that_opens_the_gripper_is_no_close() -> None:
    rig = BendRig()
    fus = ForceFusion(Compliance(stiffness=K, grip_coupling=COUPLING, grip_press_effort=SPLAY),
                      "mechanics", lift_full_effort=FULL)
    for _ in range(200):
        fus.update(*rig.step(-rig.speed / 30 if rig.force() < 3.0 else 0.0))
    for i in range(40):
        visual, robot = rig.step(0.0)
        pushed = {**robot.positions, "gripper": 0.04 + 0.0001 * min(i, 20)}
        efforts = {**robot.efforts, "gripper": robot.efforts["gripper"] - 0.01 * min(i, 20)}
        st = fus.update(visual, RobotState(timestamp=robot.timestamp, positions=pushed,
                                           efforts=efforts))
    assert fus.bending == 0.0
    assert st.force == pytest.approx(3.0, abs=0.5)
