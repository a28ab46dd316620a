"""The ``sim`` camera: renders one of the world's fixed cameras with MuJoCo's offscreen renderer.

Each read advances the lock-step world to this camera's next frame time (tick k of the control
rate) and renders it. Intrinsics and extrinsics are exact, so the surface -> image homography
is exact too: surface point (x, y, 0) maps to pixel (u, v) with u the column, pixel centres at
integer coordinates. With ``imaging`` (off by default) each render goes through a real camera's
imaging (:mod:`vpec_sim.imaging`) and the frames carry the homography a ChArUco calibration of
it would give instead of the exact one.
"""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING, Any

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from vpec_sim.imaging import Imaging, ImagingPipeline, draw_imaging
from vpec_sim.scene import LIGHTINGS, SENSOR_H, SENSOR_W
from vpec_skills.errors import CameraError, InvalidInputError
from vpec_skills.interfaces import Camera
from vpec_skills.types import CameraIntrinsics, FloatArray, Frame
from vpec_skills.utils import signals_held

if TYPE_CHECKING:
    from vpec_sim.driver import SimDriver
    from vpec_sim.world import World


def camera_matrices(
    world: World, cam: int, width: int, height: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(K, R, t) of MuJoCo camera ``cam`` in OpenCV convention: x_cam = R @ x_world + t."""
    m, d = world.model, world.data
    fovy = math.radians(float(m.cam_fovy[cam]))
    f = 0.5 * height / math.tan(0.5 * fovy)
    K = np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])
    R_mj = d.cam_xmat[cam].reshape(3, 3)
    R = np.diag([1.0, -1.0, -1.0]) @ R_mj.T
    t = -R @ d.cam_xpos[cam]
    return K, R, t


def surface_homography(K: FloatArray, R: FloatArray, t: FloatArray) -> FloatArray:
    """Homography from the surface plane z = 0 (m) into the image (px)."""
    H = K @ np.column_stack([R[:, 0], R[:, 1], t])
    return np.asarray(H / H[2, 2], dtype=np.float64)


class SimCamera(Camera):
    """A simulated RGB camera of the capture rig.

    Args:
        driver: the :class:`~vpec_sim.driver.SimDriver` whose world to render.
        view: camera index (0-3 on the rig) or name.
        width, height: image size in pixels (default 480 x 384, VPEC-Net's input).
        lighting: "both", "left" or "right" lamp(s) on; default the scene's.
        motion_blur: exposure time in seconds (averaging sub-step renders), or None.
        blur_samples: renders averaged per frame when blurring.
        shadows: cast shadows from one lamp (about 2-3x the render time on a CPU renderer).
        imaging: a real camera's imaging: an :class:`~vpec_sim.imaging.Imaging`, or a profile
            name (``usb``, ``realsense``, ``mixed``) drawn with ``imaging_seed`` and the camera;
            None or "off": the exact render. Its exposure time sets ``motion_blur`` unless
            that is given.
        imaging_seed: seeds a profile's draw.
    """

    def __init__(
        self,
        driver: SimDriver,
        view: int | str = 0,
        width: int = 480,
        height: int = 384,
        lighting: str | None = None,
        motion_blur: float | None = None,
        blur_samples: int = 3,
        shadows: bool = True,
        imaging: Imaging | str | None = None,
        imaging_seed: int = 0,
    ) -> None:
        world = getattr(driver, "world", None)
        if world is None:
            raise InvalidInputError("SimCamera needs a SimDriver (the sim world to render)")
        self.world: World = world
        names = world.info.cameras
        if isinstance(view, str):
            if view not in names:
                raise InvalidInputError(f"no camera {view!r}; cameras: {', '.join(names)}")
            self.name = view
        else:
            if not (0 <= int(view) < len(names)):
                raise InvalidInputError(
                    f"view {view} out of range; the scene has {len(names)} cameras"
                )
            self.name = names[int(view)]
        if width <= 0 or height <= 0 or width > 1920 or height > 1200:
            raise InvalidInputError(f"image size {width} x {height} must be within 1920 x 1200")
        lighting = lighting or world.scene.lighting
        if lighting not in LIGHTINGS:
            raise InvalidInputError(f"lighting {lighting!r} is not one of {', '.join(LIGHTINGS)}")
        if motion_blur is not None and not (0 < motion_blur <= 0.1):
            raise InvalidInputError("motion_blur is an exposure time in (0, 0.1] seconds")
        self.width, self.height = int(width), int(height)
        self.lighting = lighting
        self.motion_blur = motion_blur
        self.blur_samples = max(2, int(blur_samples))
        self.shadows = bool(shadows)
        self.cam_id = int(world.model.camera(self.name).id)
        K, R, t = camera_matrices(world, self.cam_id, self.width, self.height)
        self.K, self.R, self.t = K, R, t
        self.intrinsics = CameraIntrinsics(K, np.zeros(5), self.width, self.height)
        self.homography = surface_homography(K, R, t)
        self.imaging: ImagingPipeline | None = None
        if isinstance(imaging, str) and imaging != "off":
            imaging = draw_imaging(imaging, [int(imaging_seed), self.cam_id])
        if isinstance(imaging, Imaging):
            self.imaging = ImagingPipeline(imaging, K, R, t, self.width, self.height,
                                           (SENSOR_W / 2, SENSOR_H / 2))
            self.intrinsics = CameraIntrinsics(K, self.imaging.calibrated_dist, self.width,
                                               self.height)
            self.homography = self.imaging.homography
            if self.motion_blur is None:
                self.motion_blur = min(imaging.exposure_s, 0.1)
        self._frames = 0
        self._renderer: Any = None
        self._last_tick: int | None = None
        self.closed = False

    def open(self) -> None:
        self.closed = False

    def close(self) -> None:
        if self._renderer is not None:
            with signals_held():
                self._renderer.close()
            self._renderer = None
        self.closed = True

    def _render(self) -> np.ndarray:
        with signals_held():
            return self._render_held()

    def _render_held(self) -> np.ndarray:
        if self._renderer is None:
            try:
                self._renderer = mujoco.Renderer(self.world.model, self.height, self.width)
            except Exception as exc:
                raise CameraError(
                    f"cannot start the MuJoCo renderer (MUJOCO_GL=egl?): {exc}"
                ) from exc
        m = self.world.model
        on = {"both": (1, 1), "left": (1, 0), "right": (0, 1)}[self.lighting]
        shadow = "left" if on[0] else "right"
        for key, flag in zip(("left", "right"), on, strict=True):
            lid = m.light(self.world.info.lights[key]).id
            m.light_active[lid] = flag
            m.light_castshadow[lid] = self.shadows and key == shadow
        self.world.update_visuals()
        self._renderer.update_scene(self.world.data, camera=self.cam_id)
        return np.asarray(self._renderer.render())

    def read(self) -> Frame:
        """Advance the world to this camera's next frame time and render it."""
        if self.closed:
            raise CameraError(f"camera {self.name!r} is closed")
        w = self.world
        k = w.tick if self._last_tick is None else max(self._last_tick + 1, w.tick)
        if self.motion_blur and k > w.tick:
            w.advance_to_tick(k - 1)
            n_exp = min(w.n_sub, max(1, round(self.motion_blur / w.dt)))
            picks = set(
                np.linspace(w.n_sub - n_exp, w.n_sub - 1, self.blur_samples).round().astype(int)
            )
            acc = np.zeros((self.height, self.width, 3), np.float32)
            count = [0]

            def grab(i: int) -> None:
                if i in picks:
                    acc[...] += self._render()
                    count[0] += 1

            w.step_tick(on_substep=grab)
            img = np.clip(acc / max(count[0], 1) + 0.5, 0, 255).astype(np.uint8)
        else:
            w.advance_to_tick(k)
            img = self._render().copy()
        self._last_tick = w.tick
        if self.imaging is not None:
            img = self.imaging.apply(img, w.time, self._frames)
        self._frames += 1
        w.remember()
        return Frame(
            image=img,
            timestamp=w.time,
            camera=self.name,
            intrinsics=self.intrinsics,
            homography=self.homography.copy(),
        )

    def project(self, points_world: Any) -> FloatArray:
        """Project world points (N, 3) into this camera's image (N, 2) in pixels (through the
        lens and the undistortion, with imaging)."""
        if self.imaging is not None:
            return self.imaging.project(points_world)
        P = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        c = P @ self.R.T + self.t
        uv = c @ self.K.T
        return uv[:, :2] / uv[:, 2:3]
