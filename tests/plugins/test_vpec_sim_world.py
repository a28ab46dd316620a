"""The world's physics and control: compliance calibration, monotonic force, limits, faults,
imperfections, determinism."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from vpec_sim.objects import CATALOGUE
from vpec_sim.world import World


@pytest.fixture(scope="module")
def tendon() -> World:
    return World("tendon_sensor", seed=0)


def _press_curve(w: World, depths: list[float]) -> list[float]:
    w.reset()
    l0 = w.positions()["lift"]
    out = []
    for dz in depths:
        w.command("lift", l0 - dz)
        w.advance(1.2)
        out.append(w.ground_truth().force)
    return out


def test_lateral_deflection_matches_paper(tendon: World) -> None:
    """5 N of lateral load at a fingertip deflects it about 4 cm (paper Fig. 6), within 25%."""
    for direction in ((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0)):
        tendon.reset()
        d = tendon.fingertip_deflection(5.0, direction)
        lateral = float(np.linalg.norm(d))
        assert 0.03 <= lateral <= 0.05, (direction, d)
    tendon.reset()
    side = tendon.fingertip_deflection(5.0, (0.0, 1.0, 0.0))
    assert 0.01 < abs(side[1]) < 0.05


def test_pressing_lower_gives_more_force(tendon: World) -> None:
    depths = [0.030, 0.041, 0.043, 0.045, 0.048, 0.052]
    forces = _press_curve(tendon, depths)
    assert forces[0] == 0.0
    assert all(b > a for a, b in itertools.pairwise(forces[1:])), forces
    assert 0.5 < forces[2] < 15.0


def test_cup_lips_spread_visibly_with_force(tendon: World) -> None:
    """The rubber lips are at rest in the air and spread further the harder a cup presses
    (millimetres at a few newtons, so a camera can see it), their bottoms on the cup's rim."""
    lips = [lip for _, lip, _, _ in tendon._lips]
    rest = np.array([size0[0] for _, _, size0, _ in tendon._lips])
    bottoms = []
    radii = []
    tendon.reset()
    l0 = tendon.positions()["lift"]
    for dz in (0.030, 0.043, 0.048):
        tendon.reset()
        tendon.command("lift", l0 - dz)
        tendon.advance(1.2)
        tendon.update_visuals()
        radii.append(tendon.model.geom_size[lips, 0].copy())
        bottoms.append(tendon.model.geom_pos[lips, 2] - tendon.model.geom_size[lips, 1])
    np.testing.assert_allclose(radii[0], rest)
    assert np.all(radii[1] > rest + 0.0005), (radii[1] - rest)
    assert np.all(radii[2] > radii[1]), (radii[2] - radii[1])
    np.testing.assert_allclose(bottoms[2], bottoms[0], atol=1e-9)
    tendon.reset()


def test_pneumatic_tips_squash_with_their_spring() -> None:
    """An unsquashed tip's bulge is out of sight; a pressed tip's bulge hangs from its distal
    link, its bottom where the link's rounded end was, and spreads more under a harder press."""
    w = World("pneumatic_sensor", seed=0)
    assert len(w._squashed) == 2
    l0 = w.positions()["lift"]
    spreads = []
    for dz in (0.0, 0.046, 0.058):
        w.reset()
        w.command("lift", l0 - dz)
        w.advance(1.2)
        w.update_visuals()
        spread = 0.0
        for geom, _q, body, _rest, radius, length in w._squashed:
            size, pos = w.model.geom_size[geom], w.data.geom_xpos[geom]
            if size[0] < 1e-4:
                assert pos[2] < -1.0
                continue
            rot = w.data.xmat[body].reshape(3, 3)
            end = w.data.xpos[body] + rot @ np.array([0.0, 0.0, -length - radius])
            np.testing.assert_allclose(pos - rot[:, 2] * size[2], end, atol=1e-9)
            spread = max(spread, float(size[0] / radius))
        spreads.append(spread)
    assert spreads[0] == 0.0
    assert spreads[1] > 1.0, spreads
    assert spreads[2] > spreads[1], spreads


def test_visual_cues_are_drawn_where_the_scene_is() -> None:
    """While the arm slides a pressed pneumatic finger, the bulges' world poses (what the
    renderer draws) follow this tick's links, not the last tick's; the cues are computed only
    when a render asks for them."""
    w = World("pneumatic_sensor", seed=0)
    w.command("lift", w.positions()["lift"] - 0.052)
    w.advance(1.0)
    w.command("arm", w.positions()["arm"] + 0.05)
    w.advance(0.3)
    bulges = [tip[0] for tip in w._squashed]
    w.update_visuals()
    before = w.data.geom_xpos[bulges].copy()
    w.step_tick()
    np.testing.assert_array_equal(w.data.geom_xpos[bulges], before)
    w.update_visuals()
    moved = 0.0
    for (geom, _q, body, _rest, radius, length), old in zip(w._squashed, before, strict=True):
        assert w.model.geom_size[geom, 0] > 1e-4, "the finger should be pressed"
        rot = w.data.xmat[body].reshape(3, 3)
        half = w.model.geom_size[geom, 2]
        np.testing.assert_allclose(
            w.data.geom_xpos[geom],
            w.data.xpos[body] + rot @ np.array([0.0, 0.0, -length - radius + half]), atol=1e-12)
        np.testing.assert_allclose(w.data.geom_xmat[geom], w.data.xmat[body], atol=1e-12)
        moved = max(moved, float(np.linalg.norm(w.data.geom_xpos[geom] - old)))
    assert moved > 1e-6, "the slide should move the bulges between ticks"


def test_cup_lips_are_drawn_on_their_cups(tendon: World) -> None:
    tendon.reset()
    tendon.command("lift", tendon.positions()["lift"] - 0.045)
    tendon.advance(1.0)
    tendon.update_visuals()
    m, d = tendon.model, tendon.data
    for _, lip, _, _ in tendon._lips:
        body = m.geom_bodyid[lip]
        np.testing.assert_allclose(
            d.geom_xpos[lip], d.xpos[body] + d.xmat[body].reshape(3, 3) @ m.geom_pos[lip],
            atol=1e-12)
    tendon.reset()


def test_pneumatic_is_softer_and_monotonic() -> None:
    w = World("pneumatic_sensor", seed=0)
    depths = [0.040, 0.046, 0.052, 0.058]
    forces = _press_curve(w, depths)
    assert all(b > a for a, b in itertools.pairwise(forces)), forces
    assert forces[-1] < 10.0


def test_effort_limit_trips_and_stops_the_lift(tendon: World) -> None:
    tendon.reset()
    tendon.axes["lift"].limit = 0.3
    tendon.command("lift", 0.0)
    tendon.advance(4.0)
    assert "lift:effort_limit" in tendon.faults
    q = tendon.positions()["lift"]
    tendon.advance(1.0)
    assert abs(tendon.positions()["lift"] - q) < 1e-3
    assert not tendon.moving
    # the honest effort (2 Hz filter, 50 ms past the limit, friction) trips late, not exactly
    assert 0.3 <= abs(tendon.efforts()["lift"]) < 0.75
    f = tendon.ground_truth().force
    assert 0.15 * 45 < f < 0.75 * 45
    tendon.command("lift", tendon.positions()["lift"] + 0.05)
    assert "lift:effort_limit" not in tendon.faults
    tendon.axes["lift"].limit = 0.6


def test_speed_limits(tendon: World) -> None:
    tendon.reset()
    a0 = tendon.positions()["arm"]
    tendon.command("arm", a0 + 0.3)
    tendon.set_speed("arm", 5.0)
    tendon.advance(0.5)
    assert tendon.positions()["arm"] - a0 <= 0.4 * 0.5 + 1e-3
    tendon.reset()
    l0 = tendon.positions()["lift"]
    tendon.command("lift", l0 + 0.1)
    tendon.advance(0.5)
    moved = tendon.positions()["lift"] - l0
    assert 0.02 < moved <= 0.11 * 0.5 + 1e-3


def test_same_seed_same_world() -> None:
    a, b = World("tendon_table", seed=3), World("tendon_table", seed=3)
    for w in (a, b):
        w.command("base", 0.05)
        w.command("lift", w.positions()["lift"] - 0.02)
        w.advance(1.5)
    assert np.array_equal(a.data.qpos, b.data.qpos)
    c = World("tendon_table", seed=4)
    c.command("base", 0.05)
    c.command("lift", c.positions()["lift"] - 0.02)
    c.advance(1.5)
    assert not np.allclose(a.base_pose()[:2], c.base_pose()[:2], atol=1e-5)


def test_carpet_slip_hidden_from_odometry_and_switchable() -> None:
    errs = []
    for seed in range(3):
        w = World("tendon_table", seed=seed)
        w.command("base", 0.1)
        w.advance(3.5)
        errs.append(w.base_pose()[0] - w.positions()["base"])
        assert abs(w.positions()["base"] - 0.1) < 2e-3
    assert max(abs(e) for e in errs) > 5e-4
    ideal = World("tendon_table", seed=0, imperfections=False)
    ideal.command("base", 0.1)
    ideal.advance(3.5)
    assert abs(ideal.base_pose()[0] - 0.1) < 1e-3
    assert abs(ideal.base_pose()[1]) < 1e-4


def test_backlash_on_reversal() -> None:
    w = World("tendon_table", seed=0)
    l0 = w.positions()["lift"]
    w.command("lift", l0 + 0.01)
    w.advance(1.0)
    q_up = float(w.data.qpos[w._qadr["lift"]])
    w.command("lift", l0 + 0.0095)
    w.advance(1.0)
    q_back = float(w.data.qpos[w._qadr["lift"]])
    assert abs(q_back - q_up) < 1e-4
    assert abs(w.positions()["lift"] - (l0 + 0.0095)) < 2e-4


def _slide(w: World) -> tuple[int, float]:
    from vpec_sim.driver import SimDriver

    drv = SimDriver(w.scene, seed=0)
    drv.press_until(4.0)
    x0 = drv.world.tip_positions()[0, 0]
    drv.set_speed("base", 0.02)
    drv.move_by("base", 0.04)
    switches, last = 0, drv.world._tips[0].stuck
    for _ in range(75):
        drv.step(1)
        now = drv.world._tips[0].stuck
        switches += now != last
        last = now
    return switches, float(drv.world.tip_positions()[0, 0] - x0)


def test_stick_slip_while_sliding_and_switch_off() -> None:
    on = World("tendon_table", seed=0)
    off = World("tendon_table", seed=0, imperfections={"stick_slip": False})
    switches_on, moved_on = _slide(on)
    switches_off, moved_off = _slide(off)
    assert switches_on >= 2 and switches_off == 0
    # The compliant fingers lag the base while friction drags the tips.
    assert 0.02 < moved_on < 0.039 and 0.02 < moved_off < 0.039


def test_all_table_ii_objects_rest_stably() -> None:
    w = World("grasp_objects", seed=0)
    before = {n: w.object_pose(n) for n in w.info.object_bodies}
    w.advance(1.0)
    for name, (x, y, z, _) in before.items():
        x1, y1, z1, _ = w.object_pose(name)
        assert abs(x1 - x) < 2e-3 and abs(y1 - y) < 2e-3, name
        assert abs(z1 - z) < 2e-3, name
        assert z1 > 0.0, name


def test_a_kicked_cylinder_stops_rolling() -> None:
    """A lying battery and a cable spun at 10 rad/s about their long axes (the body's x; a free
    joint's angular velocity is in the body's frame) roll a few millimetres and stop: their
    contact resists rolling (``ROLLING``), as a real one's does. Without it they roll on."""
    w = World("grasp_objects", seed=0)
    m, d = w.model, w.data
    for name in ("aa_battery", "cable_segment"):
        body = w._object_body(name)
        va = int(m.jnt_dofadr[m.body_jntadr[body]])
        x0, y0, _, _ = w.object_pose(name)
        d.qvel[va + 3: va + 6] = (10.0, 0.0, 0.0)
        w.advance(1.0)
        x1, y1, _, _ = w.object_pose(name)
        assert np.hypot(x1 - x0, y1 - y0) < 0.01, name
        assert np.linalg.norm(d.qvel[va: va + 3]) < 1e-3, name
    assert CATALOGUE["aa_battery"].rolls and CATALOGUE["cable_segment"].rolls
    assert not CATALOGUE["penny"].rolls
