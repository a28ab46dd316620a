"""The sim's ``truth`` detector: true poses projected through the frame, only by name."""

from __future__ import annotations

import numpy as np
import pytest

from vpec_skills.errors import InvalidInputError
from vpec_skills.registry import load_detector
from vpec_skills.types import Frame, GroundTruth

H = np.array([[1000.0, 0, 5], [0, 1000.0, 7], [0, 0, 1]])


class Src:
    def ground_truth(self) -> GroundTruth:
        return GroundTruth(0.0, 0.0, objects={"penny": (0.01, 0.02, 0.0, 0.0),
                                              "washer": (0.02, 0.02, 0.03, 0.0)})


def test_it_projects_the_poses_of_objects_lying_on_the_surface() -> None:
    det = load_detector("truth", driver=Src(), labels="penny,washer")
    (d,) = det.detect(Frame(np.zeros((40, 40, 3), np.uint8), 0.0, homography=H))
    assert d.label == "penny" and d.centroid == pytest.approx((15.0, 27.0))
    assert "ground truth" in det.describe()


def test_it_needs_a_driver_that_knows_the_truth() -> None:
    from vpec_sim.truth_detector import TruthDetector

    with pytest.raises(InvalidInputError, match="ground truth"):
        TruthDetector(object())  # type: ignore[arg-type]
