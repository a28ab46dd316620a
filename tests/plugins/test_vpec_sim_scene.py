"""Scene files: presets load, bad files fail with the bad key named, round trips."""

from __future__ import annotations

from pathlib import Path

import pytest
from vpec_sim.scene import Imperfections, load_scene, presets, scene_from_dict, scene_to_dict

from vpec_skills.errors import InvalidInputError


def test_presets_cover_the_papers_setups() -> None:
    names = presets()
    for want in (
        "tendon_sensor",
        "tendon_table",
        "pneumatic_sensor",
        "pneumatic_table",
        "grasp_penny",
        "grasp_objects",
    ):
        assert want in names
    assert load_scene("pneumatic_table").gripper == "pneumatic"
    assert load_scene("tendon_table").sensor is False
    assert len(load_scene("grasp_objects").objects) == 13
    assert len(load_scene(None).cameras) == 4


@pytest.mark.parametrize(
    ("doc", "needle"),
    [
        ({"gripperr": "tendon"}, "'gripperr'"),
        ({"gripper": "rigid"}, "rigid"),
        ({"table": {"colour": [1, 1, 1]}}, "'colour'"),
        ({"robot": {"heigth": 0.04}}, "'heigth'"),
        ({"objects": [{"kind": "pennny"}]}, "pennny"),
        ({"objects": [{"kind": "penny", "z": 0.1}]}, "'z'"),
        ({"objects": [{"kind": "penny", "spec": {"weight": 1}}]}, "weight"),
        ({"imperfections": {"carpet": {"sigma": 0.1}}}, "'sigma'"),
        ({"imperfections": {"stick_slip": {"static": 0.3, "kinetic": 0.6}}}, "kinetic"),
        ({"lighting": "dim"}, "dim"),
        ({"seed": 1.5}, "seed"),
        ({"timestep": 0.05}, "timestep"),
        ({"cameras": [{"pos": [0, 0, 1]}]}, "'target'"),
        ({"markers": [[0.1]]}, "markers[0]"),
        ({"sensor_look": "glass"}, "sensor_look"),
    ],
)
def test_bad_scene_names_the_problem(doc: dict[str, object], needle: str) -> None:
    with pytest.raises(InvalidInputError) as info:
        scene_from_dict(doc)
    assert needle in str(info.value)


def test_bad_files(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("gripper: tendon\ntable: {texture: marble}\n")
    with pytest.raises(InvalidInputError, match="texture"):
        load_scene(bad)
    broken = tmp_path / "broken.yaml"
    broken.write_text("gripper: [tendon\n")
    with pytest.raises(InvalidInputError, match="not valid YAML"):
        load_scene(broken)
    with pytest.raises(InvalidInputError, match="does not exist"):
        load_scene(tmp_path / "missing.yaml")
    with pytest.raises(InvalidInputError, match="presets"):
        load_scene("no_such_preset")


def test_user_file_with_user_object(tmp_path: Path) -> None:
    f = tmp_path / "mine.yaml"
    f.write_text(
        "gripper: pneumatic\nsensor: false\nseed: 7\nimperfections: {carpet: false}\n"
        "objects:\n  - {name: eraser, spec: {shape: box, size: [0.04, 0.02, 0.01], mass: 0.01},"
        " x: 0.1, y: 0.05, yaw: 0.3}\n"
    )
    sc = load_scene(f)
    assert sc.name == "mine" and sc.seed == 7 and sc.gripper == "pneumatic"
    assert sc.objects[0].name == "eraser" and sc.objects[0].spec.size == (0.04, 0.02, 0.01)
    assert sc.imperfections.carpet is False and sc.imperfections.backlash is True


def test_round_trip_and_switch_off() -> None:
    sc = load_scene("grasp_objects")
    again = scene_from_dict(scene_to_dict(sc))
    assert again == sc
    off = scene_from_dict({"imperfections": False}).imperfections
    assert off == Imperfections.off()
    assert scene_from_dict({"imperfections": True}).imperfections == Imperfections()


def test_unreachable_start_is_rejected() -> None:
    from vpec_sim.model import build_mjcf

    with pytest.raises(InvalidInputError, match=r"robot\.y"):
        build_mjcf(scene_from_dict({"robot": {"y": 0.5}}))
    with pytest.raises(InvalidInputError, match=r"robot\.height"):
        build_mjcf(scene_from_dict({"robot": {"height": 0.5}}))


def test_sensor_drawn_as_the_table_still_senses() -> None:
    """The table look changes the drawing only: same geometry, the slab hidden under a flush top."""
    from vpec_sim.model import build_mjcf

    pad, pad_info = build_mjcf(load_scene("tendon_sensor"))
    table, table_info = build_mjcf(scene_from_dict({"sensor_look": "table"}))
    assert 'name="sensor_area"' in pad and 'name="sensor_area"' not in table
    sensor = next(line for line in table.splitlines() if 'name="sensor"' in line)
    assert 'group="3"' in sensor and 'group="3"' not in next(
        line for line in pad.splitlines() if 'name="sensor"' in line
    )
    assert 'name="table_top"' in table and 'name="table_top"' not in pad
    assert table_info.sensor_geom == pad_info.sensor_geom == "sensor"
    assert scene_from_dict(scene_to_dict(scene_from_dict({"sensor_look": "table"}))).sensor_look \
        == "table"
