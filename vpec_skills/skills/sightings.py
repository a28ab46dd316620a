"""Where an object detector sees an object over several frames.

A skill reaches the camera's pixels only through a detector plugin
(:class:`~vpec_skills.interfaces.ObjectDetector`); :class:`Sightings` asks it about each frame
and keeps what it found, so one unlucky frame neither places nor loses the object.
"""

from __future__ import annotations

import numpy as np

from vpec_skills.interfaces import ObjectDetector
from vpec_skills.types import BoolArray, Detection, FloatArray, Frame


class Sightings:
    """The detections of one object (``label``, or the detector's best) over the frames so far.

    Args:
        detector: the detector asked about each frame.
        label: which detection to take (None = the detector's best).
        needed: sightings before the object counts as located.
    """

    def __init__(self, detector: ObjectDetector, label: str | None, needed: int = 3) -> None:
        self.detector = detector
        self.label = label
        self.needed = needed
        self.found: list[Detection] = []
        self.tries = 0

    def pick(self, frame: Frame, robot: BoolArray | None = None) -> Detection | None:
        """The detector's best detection of the object in ``frame``, or None; with ``robot``
        (the gripper's silhouette from kinematics) set aside where given."""
        dets = (self.detector.detect(frame) if robot is None
                else self.detector.detect_beside(frame, robot))
        for d in dets:
            if self.label is None or d.label == self.label:
                return d
        return None

    def look(self, frame: Frame, robot: BoolArray | None = None) -> None:
        """Ask the detector about ``frame`` (one try) and keep what it found."""
        self.tries += 1
        d = self.pick(frame, robot)
        if d is not None:
            self.found.append(d)

    def restart(self, seen: Detection | None = None, tries: int = 0) -> None:
        """Forget the sightings, keeping ``seen`` (a sighting made elsewhere) as the first."""
        self.found = [seen] if seen is not None else []
        self.tries = tries

    def centroid(self) -> FloatArray | None:
        """The median centroid (px) once there are ``needed`` sightings, else None."""
        if len(self.found) < self.needed:
            return None
        c = np.median(np.array([x.centroid for x in self.found]), axis=0)
        return np.asarray(c, dtype=np.float64)

    def why_not(self) -> str:
        """Why the object is not located, for a NO_OBJECT message."""
        what = f"{self.label!r}" if self.label else "an object"
        return (f"the detector found {what} in {len(self.found)} of {self.tries} frames "
                f"({self.needed} needed); it looked for {self.detector.describe()}")
