"""The ``oracle`` estimator: the world's ground-truth surface pressure warped into a frame.

It takes the same path real sensor labels take in VPEC (a taxel image warped through the
surface -> image homography), so skills can be tested end to end without a network. The taxel
image is the wide ground-truth grid (0.7 x 0.5 m around the sensor, same 1.25 mm pitch), so
contacts off the sensor area (on a plain table) are seen too.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from vpec_sim.groundtruth import WIDE_ORIGIN
from vpec_sim.scene import SENSOR_PITCH
from vpec_skills.errors import InvalidInputError
from vpec_skills.interfaces import PressureEstimator
from vpec_skills.pressure import pixel_area_map, warp_to_image
from vpec_skills.types import Frame, GroundTruth, PressureImage, check_gripper

if TYPE_CHECKING:
    from vpec_sim.driver import SimDriver


class OracleEstimator(PressureEstimator):
    """Ground-truth pressure for sim frames (perfect estimator).

    Args:
        driver: the :class:`~vpec_sim.driver.SimDriver` whose world rendered the frames.
        camera: optional camera (unused except for its name; frames carry their homography).
        gripper: optional check that the world's gripper is the expected one.
    """

    def __init__(self, driver: SimDriver, camera: Any = None, gripper: str | None = None) -> None:
        world = getattr(driver, "world", None)
        if world is None:
            raise InvalidInputError("OracleEstimator needs a SimDriver (the sim world)")
        self.world = world
        self.gripper = world.info.gripper
        if gripper is not None and check_gripper(gripper) != self.gripper:
            raise InvalidInputError(
                f"oracle for gripper {gripper!r}, but the world's gripper is {self.gripper!r}"
            )
        self.camera = camera
        world.keep_history = True
        self._areas: dict[tuple[bytes, int, int], np.ndarray] = {}

    def ground_truth_at(self, timestamp: float) -> GroundTruth:
        """The world's ground truth at ``timestamp`` (now, or a camera frame of the last 15
        ticks)."""
        return self._at(timestamp)[0]

    def _at(self, timestamp: float) -> tuple[GroundTruth, np.ndarray]:
        w = self.world
        tick = round(timestamp * w.control_rate)
        if abs(tick / w.control_rate - timestamp) > 1e-6:
            raise InvalidInputError(f"timestamp {timestamp} is not a tick of the sim clock")
        if tick == w.tick:
            return w.ground_truth(), w.wide_pressure()
        if tick in w.history:
            old: tuple[GroundTruth, np.ndarray] = w.history[tick]
            return old
        raise InvalidInputError(
            f"no ground truth for t={timestamp:.4f} s (world at {w.time:.4f} s; only the last 15 "
            "ticks are kept)"
        )

    def estimate(self, frame: Frame) -> PressureImage:
        if frame.homography is None:
            raise InvalidInputError(
                "the oracle needs a frame with a homography (a sim camera frame)"
            )
        _, wide = self._at(frame.timestamp)
        w, h = frame.size
        x0, y0 = WIDE_ORIGIN
        shift = np.array([[1.0, 0.0, x0], [0.0, 1.0, y0], [0.0, 0.0, 1.0]])
        p = warp_to_image(wide, SENSOR_PITCH, frame.homography @ shift, w, h)
        key = (frame.homography.tobytes(), w, h)
        area = self._areas.get(key)
        if area is None:
            area = pixel_area_map(frame.homography, w, h)
            self._areas = {key: area}
        return PressureImage(p, frame.homography, area, frame.timestamp, frame.camera)
