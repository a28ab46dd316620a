"""The shared :class:`SkillContext` and the :class:`Observation` one control step produces.

``SkillContext.step()`` reads a frame, estimates pressure, filters it, reads the robot (and ground
truth where the driver has it) and appends the step's telemetry row to ``trace``.
"""

from __future__ import annotations

import math
import time
import warnings
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from vpec_skills.compliance import Compliance
from vpec_skills.errors import InvalidInputError
from vpec_skills.filters import PressureFilter
from vpec_skills.fusion import ForceFusion, FusionConfig, check_sense
from vpec_skills.interfaces import (
    Camera,
    GroundTruthSource,
    ObjectDetector,
    PressureEstimator,
    RobotDriver,
)
from vpec_skills.types import (
    FloatArray,
    Frame,
    GroundTruth,
    PressureImage,
    PressureState,
    RobotState,
)


@dataclass(frozen=True)
class Observation:
    """Everything one control step knows: the frame, its pressure, filtered state, robot, truth."""

    index: int
    t: float
    dt: float
    frame: Frame
    pressure: PressureImage | None
    state: PressureState
    robot: RobotState
    truth: GroundTruth | None
    frozen_frames: int = 0
    identical_frames: int = 0
    visual: PressureState | None = None
    """The pressure filter's own state (the camera's sense) where ``state`` is fused."""

    @property
    def homography(self) -> FloatArray | None:
        """The surface homography of this step: the pressure state's, else the frame's."""
        return self.state.homography if self.state.homography is not None \
            else self.frame.homography


Observer = Callable[[Observation, dict[str, Any]], None]


MOVED_M = 5e-4
"""Lift, arm or base travel (m) that must change the image: more while it stays identical
means the camera is frozen."""


def travel(before: dict[str, float] | None, now: dict[str, float]) -> float:
    """Largest lift, arm or base displacement (m) between two sets of joint positions."""
    if before is None:
        return 0.0
    return max(
        (abs(now[j] - before[j]) for j in ("lift", "arm", "base") if j in now and j in before),
        default=0.0,
    )


def joint_positions(obs: Observation, joints: Sequence[str]) -> FloatArray:
    """The positions of ``joints`` as a vector; a clear error if the driver lacks one."""
    try:
        return np.array([obs.robot.positions[j] for j in joints], dtype=np.float64)
    except KeyError as exc:
        raise InvalidInputError(f"the driver reports no {exc.args[0]!r} position") from None


def _unusable(pimg: PressureImage, frame: Frame) -> str | None:
    """Why an estimate cannot be used as a measurement (None if it can)."""
    w, h = frame.size
    if pimg.pressure.shape != (h, w):
        return f"estimate shape {pimg.pressure.shape} differs from the frame's {(h, w)}"
    if not np.isfinite(pimg.pressure).all():
        return "estimate contains NaN or infinite pressure"
    return None


def make_fusion(
    driver: RobotDriver,
    sense: str,
    compliance: Compliance | None = None,
    config: FusionConfig | None = None,
) -> ForceFusion | None:
    """The force fusion for ``sense`` on ``driver``, or None for the vision-only sense.

    The compliance comes from the argument, else the driver's own
    (:meth:`~vpec_skills.interfaces.RobotDriver.compliance`). A driver that gives neither a
    compliance nor the lift's full-scale effort gets the vision-only sense, with a warning;
    ``mechanics`` then is an error, since it has nothing else to go on.
    """
    check_sense(sense)
    if sense == "vision":
        return None
    comp = compliance if compliance is not None else driver.compliance()
    lift = float(driver.max_efforts().get("lift", math.nan))
    full = lift if math.isfinite(lift) and lift > 0 else None
    if comp is None or full is None:
        missing = "a compliance calibration" if comp is None else "the lift's full-scale effort"
        if sense == "mechanics":
            raise InvalidInputError(f"the mechanics sense needs {missing}, and "
                                    f"{type(driver).__name__} gives none")
        warnings.warn(f"{type(driver).__name__} gives no {missing.split(' ', 1)[1]}: "
                      "the skills use the vision-only force sense", stacklevel=3)
        return None
    return ForceFusion(comp, sense, lift_full_effort=full, config=config,
                       surface=driver.surface_lift())


class SkillContext:
    """What skills share: driver, camera, estimator, detector, the pressure filter and the
    force sense.

    ``step()`` is the one control step: read a frame (advances the lock-step sim), estimate
    pressure (an estimator failure is a dropped frame: the filter predicts only), update the
    filter, read the robot, fuse the force (``sense``, :func:`make_fusion`) and, where the
    driver offers it, read ground truth. Telemetry rows go to ``trace``; observers (e.g. a
    video writer) see each row after the skill has filled it.

    Args:
        sense: ``fused`` (default: the camera says whether and where, lift travel and effort
            how hard), ``mechanics`` (no visual force) or ``vision`` (the pressure filter
            alone); see :mod:`vpec_skills.fusion`.
        compliance: the gripper unit's spring, for the fused and mechanics senses; default the
            driver's own.
        period: the nominal control period (s): a camera frame's, what the force hold is
            designed for and what a first frame (which has no time step of its own) counts;
            default the pressure filter's ``nominal_dt`` (1/30 s).
    """

    def __init__(
        self,
        driver: RobotDriver,
        camera: Camera,
        estimator: PressureEstimator,
        detector: ObjectDetector | None = None,
        filter: PressureFilter | None = None,
        ground_truth: bool = True,
        sense: str = "fused",
        compliance: Compliance | None = None,
        period: float | None = None,
    ) -> None:
        self.driver = driver
        self.camera = camera
        self.estimator = estimator
        self.detector = detector
        self.filter = filter or PressureFilter()
        self.period = float(self.filter.config.nominal_dt if period is None else period)
        if not self.period > 0:
            raise InvalidInputError(f"the control period must be positive, got {self.period} s")
        self.fusion = make_fusion(driver, sense, compliance)
        self.sense = "vision" if self.fusion is None else sense
        self.truth_source: GroundTruthSource | None = (
            driver if ground_truth and isinstance(driver, GroundTruthSource) else None
        )
        self.trace: list[dict[str, Any]] = []
        self.observers: list[Observer] = []
        self.last: Observation | None = None
        self.estimator_errors = 0
        self.last_estimator_error: str | None = None
        self._index = 0
        self._frozen = 0
        self._digest: int | None = None
        self._identical = 0
        self._pose_at_change: dict[str, float] | None = None
        self._pending: dict[str, Any] | None = None
        self._step_wall = 0.0

    def step(self) -> Observation:
        """Run one control step and return its observation."""
        self._flush()
        frame = self.camera.read()
        wall0 = time.perf_counter()
        prev = self.last.t if self.last is not None else None
        t = frame.timestamp
        digest = zlib.crc32(np.ascontiguousarray(frame.image).data)
        same_image = digest == self._digest
        self._digest = digest
        if prev is not None and t <= prev:
            self._frozen += 1
            t = prev
        else:
            self._frozen = 0
        try:
            pimg: PressureImage | None = self.estimator.estimate(frame)
        except (KeyboardInterrupt, SystemExit):
            raise
        except Exception as exc:
            pimg = None
            self.estimator_errors += 1
            self.last_estimator_error = f"{type(exc).__name__}: {exc}"
        why = _unusable(pimg, frame) if pimg is not None else None
        if why is not None:
            pimg = None
            self.estimator_errors += 1
            self.last_estimator_error = why
        if self._frozen:
            pimg = None
        visual = self.filter.update(pimg, t)
        self._step_wall = time.perf_counter() - wall0
        robot = self.driver.state()
        state = visual if self.fusion is None else self.fusion.update(visual, robot)
        self._identical = self._identical + 1 if same_image else 0
        if not same_image or self._pose_at_change is None:
            self._pose_at_change = dict(robot.positions)
        moved = travel(self._pose_at_change, robot.positions) > MOVED_M
        truth = self.truth_source.ground_truth() if self.truth_source is not None else None
        obs = Observation(
            index=self._index,
            t=t,
            dt=0.0 if prev is None else t - prev,
            frame=frame,
            pressure=pimg,
            state=state,
            robot=robot,
            truth=truth,
            frozen_frames=self._frozen,
            identical_frames=self._identical if moved else 0,
            visual=visual,
        )
        self._index += 1
        self.last = obs
        self._pending = self._base_row(obs)
        self.trace.append(self._pending)
        return obs

    def describe_sense(self) -> dict[str, Any]:
        """Which force sense runs, on which gripper unit, with which compliance calibration
        (for reports: a calibration holds for the unit it was fitted on)."""
        out: dict[str, Any] = {"sense": self.sense,
                               "gripper_unit": getattr(self.driver, "gripper_unit", None)}
        if self.fusion is not None:
            out["compliance"] = self.fusion.compliance.to_dict()
            out["scale"] = self.fusion.scale
        return out

    @property
    def latency(self) -> float:
        """Seconds from a frame's capture to the moment a command sent on it acts: the
        driver's own figure where it states one (the sim's honest clock), else the wall time
        the last step took to estimate and filter its frame."""
        lat = getattr(self.driver, "latency", None)
        if isinstance(lat, (int, float)) and math.isfinite(lat):
            return float(lat)
        return self._step_wall

    def annotate(self, **values: Any) -> None:
        """Add values (phase, targets, ...) to the telemetry row of the current step."""
        if self._pending is not None:
            self._pending.update(values)

    def flush(self) -> None:
        """Hand the current row to the observers (done automatically before the next step)."""
        self._flush()

    def _flush(self) -> None:
        if self._pending is not None and self.last is not None:
            row, self._pending = self._pending, None
            for ob in self.observers:
                ob(self.last, row)

    @staticmethod
    def _base_row(obs: Observation) -> dict[str, Any]:
        s, r = obs.state, obs.robot
        row: dict[str, Any] = {
            "t": obs.t,
            "force": s.force,
            "raw_force": None if math.isnan(s.raw_force) else s.raw_force,
            "force_rate": s.force_rate,
            "contact": s.contact,
            "peak_u": s.peak_max[0] if s.peak_max else None,
            "peak_v": s.peak_max[1] if s.peak_max else None,
        }
        tip = s.fingertip_mean
        row["tips_u"], row["tips_v"] = (tip if tip else (None, None))
        row["cop_u"], row["cop_v"] = (s.cop if s.cop else (None, None))
        for j in ("lift", "arm", "base", "gripper"):
            row[j] = r.positions.get(j)
        for j in ("lift", "arm", "base", "gripper"):
            row[f"{j}_effort"] = r.efforts.get(j)
        row["faults"] = ",".join(sorted(r.faults))
        if obs.visual is not None and obs.visual is not s:
            row["force_std"] = s.force_std
            v = obs.visual
            row["visual_force"] = v.force
            row["visual_raw_force"] = None if math.isnan(v.raw_force) else v.raw_force
            row["visual_contact"] = v.contact
        if obs.truth is not None:
            row["gt_force"] = obs.truth.force
            cop = obs.truth.cop
            row["gt_cop_x"], row["gt_cop_y"] = (cop if cop else (None, None))
        return row
