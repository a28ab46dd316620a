"""Tests of the grasping experiment's shared rig (vpec_skills.experiments.grasping.grasp_table),
on the sim: the one piece the grasping and the clutter experiments lay their tables with."""

from __future__ import annotations

import pytest

from vpec_skills.experiments.grasping import SCENE, START, aperture_for, grasp_table
from vpec_skills.skills.grasp import GraspParams


def test_grasp_table_lays_the_objects_opens_the_gripper_and_reads_the_empty_close() -> None:
    pytest.importorskip("mujoco")
    at = (START[0] + 0.01, START[1] + 0.03)
    objects = [{"kind": "penny", "x": at[0], "y": at[1], "yaw": 0.5},
               {"kind": "washer", "x": at[0] + 0.04, "y": at[1], "yaw": 0.0}]
    with grasp_table("penny", objects, SCENE, 0, 12.0, 0, 480, 384, 0.0, "oracle",
                     "color") as rig:
        truth = rig.driver.ground_truth()  # type: ignore[attr-defined]
        assert set(truth.objects) == {"penny", "washer"}
        assert truth.objects["penny"][:2] == pytest.approx(at, abs=1e-3)
        assert not any(truth.held.values())
        low, high = rig.driver.joint_limits()["gripper"]
        assert rig.empty.command == min(max(GraspParams().close_aperture or 0.0, low), high)
        open_now = rig.driver.state().positions["gripper"]
        assert rig.empty.aperture < open_now - 0.01, "the gripper was not closed, or not reopened"
        assert open_now == pytest.approx(aperture_for("penny"), abs=2e-3)
        frame = rig.camera.read()
        found = rig.detector.detect(frame)
        assert found and found[0].label == "penny", "the detector is not the penny's preset"
        assert rig.estimator.estimate(frame).pressure.shape == (384, 480)


def test_grasp_table_refuses_an_unknown_estimator_naming_it() -> None:
    pytest.importorskip("mujoco")
    from vpec_skills.errors import InvalidInputError

    objects = [{"kind": "penny", "x": START[0], "y": START[1] + 0.03, "yaw": 0.0}]
    with pytest.raises(InvalidInputError, match="unknown estimator 'magic'"), \
            grasp_table("penny", objects, SCENE, 0, 12.0, 0, 480, 384, 0.0, "magic", "color"):
        pass
