"""The sim camera: determinism, exact homography, lock-step clock, lighting, motion blur."""

from __future__ import annotations

import signal

import cv2
import numpy as np
import pytest
from vpec_sim.camera import SimCamera
from vpec_sim.driver import SimDriver

from vpec_skills.errors import InvalidInputError
from vpec_skills.types import apply_homography

MARKERS = [(0.02, 0.02), (0.2, 0.03), (0.03, 0.11), (0.2, 0.11), (0.06, 0.09)]


def test_same_seed_same_image() -> None:
    imgs = []
    for _ in range(2):
        drv = SimDriver("tendon_sensor", seed=5)
        cam = SimCamera(drv, view=1, width=160, height=128)
        drv.move_by("lift", -0.043)
        for _ in range(20):
            f = cam.read()
        imgs.append(f.image)
        cam.close()
    assert np.array_equal(imgs[0], imgs[1])


@pytest.mark.parametrize("view", [0, 2, 3])
def test_surface_point_projects_where_renderer_draws_it(view: int) -> None:
    drv = SimDriver("tendon_sensor", seed=0, markers=[list(p) for p in MARKERS])
    drv.move_by("lift", 0.08)
    drv.wait_until_idle(3.0)
    cam = SimCamera(drv, view=view)
    f = cam.read()
    img = f.image.astype(int)
    red = (
        (img[..., 0] > 100) & (img[..., 0] > 2.5 * img[..., 1]) & (img[..., 0] > 2.5 * img[..., 2])
    )
    _, _, stats, cents = cv2.connectedComponentsWithStats(red.astype(np.uint8))
    assert f.homography is not None
    proj = apply_homography(f.homography, MARKERS)
    found = 0
    for p in proj:
        d = np.linalg.norm(cents[1:] - p, axis=1)
        k = int(np.argmin(d))
        if stats[k + 1, 4] >= 8:
            assert d[k] < 1.5
            found += 1
    assert found >= 4
    cam.close()


def test_lock_step_ticks_and_shared_tick() -> None:
    drv = SimDriver("tendon_sensor", seed=0, control_rate=30.0)
    a = SimCamera(drv, view=0, width=96, height=80)
    b = SimCamera(drv, view=1, width=96, height=80)
    assert a.read().timestamp == 0.0
    fa, fb = a.read(), b.read()
    assert fa.timestamp == pytest.approx(1 / 30) and fb.timestamp == pytest.approx(1 / 30)
    assert a.read().timestamp == pytest.approx(2 / 30)
    assert fa.intrinsics is not None and fa.intrinsics.width == 96
    assert fa.homography is not None
    a.close()
    b.close()


def test_lighting_and_motion_blur_change_the_image() -> None:
    drv = SimDriver("tendon_sensor", seed=0)
    with SimCamera(drv, view=0, width=120, height=96) as cam:
        both = cam.read().image.astype(float)
    with SimCamera(drv, view=0, width=120, height=96, lighting="left") as cam:
        left = cam.read().image.astype(float)
    assert abs(both.mean() - left.mean()) > 2.0
    blur_drv = SimDriver("tendon_sensor", seed=0)
    sharp_drv = SimDriver("tendon_sensor", seed=0)
    blur = SimCamera(blur_drv, view=0, width=120, height=96, motion_blur=0.03)
    sharp = SimCamera(sharp_drv, view=0, width=120, height=96)
    for d in (blur_drv, sharp_drv):
        d.set_speed("arm", 0.4)
        d.move_by("arm", 0.1)
    for _ in range(8):
        fb, fs = blur.read(), sharp.read()
    assert fb.timestamp == fs.timestamp
    assert np.abs(fb.image.astype(float) - fs.image.astype(float)).mean() > 0.05
    blur.close()
    sharp.close()


def test_bad_camera_arguments() -> None:
    drv = SimDriver("tendon_sensor", seed=0)
    with pytest.raises(InvalidInputError, match="view"):
        SimCamera(drv, view=7)
    with pytest.raises(InvalidInputError, match="lighting"):
        SimCamera(drv, lighting="disco")
    with pytest.raises(InvalidInputError, match="SimDriver"):
        SimCamera(object())  # type: ignore[arg-type]


def test_table_look_sensor_is_drawn_as_the_bare_table() -> None:
    """The table look shows no slab edge: it renders as the demo's table, which has no sensor."""
    imgs = []
    for overrides in ({"sensor_look": "table"}, {"sensor": False}):
        drv = SimDriver("tendon_sensor", seed=0, **overrides)
        with SimCamera(drv, view=0, width=160, height=128) as cam:
            imgs.append(cam.read().image.astype(float))
    slab = SimDriver("tendon_sensor", seed=0, sensor_look="table")
    slab.world.model.geom("sensor").group = 0
    with SimCamera(slab, view=0, width=160, height=128) as cam:
        shown = cam.read().image.astype(float)
    assert np.abs(imgs[0] - imgs[1]).mean() < 0.5
    assert np.abs(shown - imgs[1]).mean() > 2 * np.abs(imgs[0] - imgs[1]).mean() + 0.5


def test_a_signal_during_a_render_interrupts_after_it(monkeypatch: pytest.MonkeyPatch) -> None:
    """Rendering holds SIGINT/SIGTERM: raised inside PyOpenGL's ctypes calls, the interrupt
    would come out as ``ctypes.ArgumentError`` (a ``vpec record`` SIGTERM did)."""
    drv = SimDriver("tendon_sensor", seed=5)
    cam = SimCamera(drv, view=1, width=160, height=128)
    render = cam._render_held
    rendered = []

    def signalled() -> np.ndarray:
        signal.raise_signal(signal.SIGINT)
        rendered.append(render())
        return rendered[-1]

    monkeypatch.setattr(cam, "_render_held", signalled)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            cam.read()
    finally:
        signal.signal(signal.SIGINT, previous)
        cam.close()
    assert len(rendered) == 1 and rendered[0].shape == (128, 160, 3)
