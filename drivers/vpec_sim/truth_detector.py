"""The ``truth`` detector: the simulated world's true object poses projected into the frame.

It sees what no camera can (through the gripper, at any colour), so a score reached with it is
an upper bound on detection, not a grasping score. Nothing picks it unless it is asked for by
name (``--detector truth``); the experiments that used it say so in their headline.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vpec_skills.errors import InvalidInputError
from vpec_skills.interfaces import GroundTruthSource, ObjectDetector
from vpec_skills.types import Detection, Frame

ON_TABLE_M = 0.005
"""Objects higher than this (m) above the surface are not reported (held, not lying there)."""


class TruthDetector(ObjectDetector):
    """Detections from the world's ground-truth object poses, projected through the frame.

    Args:
        driver: a driver that offers ``ground_truth()`` (the sim's).
        labels: objects to report, best first: a sequence or a comma-separated string
            (None = every object, sorted by name).
    """

    def __init__(self, driver: GroundTruthSource, labels: Sequence[str] | str | None = None
                 ) -> None:
        if not isinstance(driver, GroundTruthSource):
            raise InvalidInputError(
                f"the truth detector needs a driver that knows the world's ground truth; "
                f"{type(driver).__name__} does not")
        if isinstance(labels, str):
            labels = [s.strip() for s in labels.split(",") if s.strip()]
        self.source = driver
        self.labels = list(labels) if labels is not None else None

    def detect(self, frame: Frame) -> list[Detection]:
        """Every wanted object lying on the surface, at its true position's pixel."""
        if frame.homography is None:
            return []
        objs = self.source.ground_truth().objects
        names = self.labels if self.labels is not None else sorted(objs)
        out = []
        for name in names:
            if name not in objs:
                continue
            x, y, z, _ = objs[name]
            if z > ON_TABLE_M:
                continue
            q = frame.homography @ np.array([x, y, 1.0])
            out.append(Detection(name, (float(q[0] / q[2]), float(q[1] / q[2]))))
        return out

    def describe(self) -> str:
        """What it reports (ground truth, said as such)."""
        which = ", ".join(self.labels) if self.labels is not None else "every object"
        return f"ground truth (not a camera): the true poses of {which} lying on the surface"
