"""Conformance tests for plugins: one pytest class per interface of :mod:`vpec_skills.interfaces`,
and one for skills.

Subclass the contract of your interface in a test module and give the fixture it names::

    import pytest
    from vpec_skills.testing.contracts import DriverContract

    class TestMyDriver(DriverContract):
        @pytest.fixture
        def make_driver(self):
            return lambda: MyDriver(port="/dev/ttyUSB0")

Each check is one rule: its docstring's first paragraph states it, and its failure message
starts with it. ``vpec check-plugin NAMESPACE NAME`` runs the same classes on a registered
plugin (:mod:`vpec_skills.testing.runner`).

Checks that command motion carry the ``vpec_motion`` marker. On a real robot they run only with
``--allow-motion`` (pytest or ``vpec check-plugin``; or ``VPEC_ALLOW_MOTION=1``); a driver that
reports ground truth (:class:`~vpec_skills.interfaces.GroundTruthSource`, a simulator) is taken
as not real unless the class says otherwise with :attr:`Contract.real_robot`.

Time is the plugin's own clock (frame timestamps, ``state().timestamp``), never the wall clock,
so a check gives the same answer on a loaded machine.
"""

from __future__ import annotations

import contextlib
import dataclasses
import inspect
import itertools
import math
import os
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any, ClassVar, NoReturn

import numpy as np
import pytest

from vpec_skills.errors import (
    CameraError,
    DriverFault,
    InvalidInputError,
    VpecError,
)
from vpec_skills.interfaces import (
    Camera,
    GroundTruthSource,
    ObjectDetector,
    PressureEstimator,
    PressureSensor,
    RobotDriver,
)
from vpec_skills.skills.context import SkillContext
from vpec_skills.skills.result import Reason, SkillResult, Status
from vpec_skills.skills.safety import Safety
from vpec_skills.skills.skill import Skill
from vpec_skills.testing.pytest_plugin import ALLOW_MOTION, MOTION_MARKER
from vpec_skills.types import JOINTS, Detection, Frame, PressureImage, SensorFrame

__all__ = [
    "CameraContract",
    "ColourReference",
    "Contract",
    "DetectorContract",
    "DriverContract",
    "EstimatorContract",
    "SensorContract",
    "SkillContract",
    "rule_of",
]

motion: pytest.MarkDecorator = getattr(pytest.mark, MOTION_MARKER)

UNIT_FACTOR = 10.0
"""How far (a factor either way) a force may be from a known press in the unit checks: a unit
slip (kPa, hPa, N/mm^2, a pitch in mm) is a factor of 100 or more; an estimate's own error is
not a unit error."""
HANG_S = 120.0
"""Wall-clock seconds after which a call that should return is taken as blocking forever."""


def rule_of(fn: Callable[..., Any]) -> str:
    """The rule a check states: its docstring's first paragraph, on one line."""
    doc = inspect.getdoc(fn) or getattr(fn, "__name__", "check")
    return " ".join(doc.split("\n\n", 1)[0].split())


class Contract:
    """What every contract shares: the rule in each failure message and the motion opt-in."""

    real_robot: ClassVar[bool | None] = None
    """Whether the plugin moves a real robot (its moving checks then need ``--allow-motion``);
    None: a driver that reports ground truth (a simulator) is not real, any other is."""
    allow_motion: ClassVar[bool] = False
    """Run the moving checks on a real robot without the command-line flag."""

    _rule_text = ""
    _motion_ok = False

    @pytest.fixture(autouse=True)
    def _vpec_rule(self, request: pytest.FixtureRequest) -> None:
        self._rule_text = rule_of(request.function)
        flag = bool(request.config.getoption(ALLOW_MOTION, default=False))
        self._motion_ok = flag or self.allow_motion or os.environ.get("VPEC_ALLOW_MOTION") == "1"

    def broken(self, detail: str) -> NoReturn:
        """Fail this check: its rule, then what broke it."""
        pytest.fail(f"{self._rule_text}\n  {detail}", pytrace=False)

    def expect(self, ok: bool, detail: str) -> None:
        """Fail this check with ``detail`` unless ``ok``."""
        if not ok:
            self.broken(detail)

    def refused(
        self, call: Callable[[], object], what: str, error: type[VpecError] = InvalidInputError
    ) -> VpecError:
        """Call ``call`` and return the ``error`` it must raise, with a message; fail otherwise."""
        try:
            call()
        except error as exc:
            self.expect(bool(str(exc).strip()), f"{what}: refused with an empty message")
            return exc
        except Exception as exc:
            self.broken(f"{what}: raised {type(exc).__name__}: {exc}; expected a "
                        f"vpec_skills.errors.{error.__name__}")
        self.broken(f"{what}: accepted; expected a vpec_skills.errors.{error.__name__}")

    def require_motion(self, driver: RobotDriver) -> None:
        """Skip a moving check on a real robot unless motion was allowed."""
        real = self.real_robot
        if real is None:
            real = not isinstance(driver, GroundTruthSource)
        if real and not self._motion_ok:
            pytest.skip(f"moves a real robot: clear its workspace and pass {ALLOW_MOTION}")


# --------------------------------------------------------------------------------- drivers

SI_SPAN = {"lift": 3.0, "arm": 2.0, "gripper": 0.5, "wrist_yaw": 4 * math.pi}
"""The widest range (m; rad for wrist_yaw) a joint can have in SI units: a lift in mm, a wrist
in degrees or a gripper in percent is far past these."""


class DriverContract(Contract):
    """The rules of a :class:`~vpec_skills.interfaces.RobotDriver`.

    Fixture to give: ``make_driver``, a callable that builds a new, unconnected driver (called
    once per check; the checks connect and close it).

    The moving checks command :attr:`motion_joint` over most of its range and back, and press
    :attr:`press_joint` toward :attr:`press_direction` until its effort limit trips (down onto
    the table, by default): clear the robot's workspace and put a table under the gripper.
    """

    motion_joint: ClassVar[str] = "lift"
    """The joint the non-blocking and timeout checks move."""
    press_joint: ClassVar[str] = "lift"
    """The joint the effort-limit check presses."""
    press_direction: ClassVar[float] = -1.0
    """Which way (sign) ``press_joint`` meets an obstacle within its range."""
    press_fraction: ClassVar[float] = 0.3
    """The effort limit (fraction of full scale) the effort check sets."""
    press_time: ClassVar[float] = 30.0
    """Seconds of the driver's clock the effort check gives the press to trip."""
    idle_timeout: ClassVar[float] = 0.2
    """The timeout (s) the timeout check hands ``wait_until_idle`` during a long move."""

    def advance(self, driver: RobotDriver, seconds: float) -> None:
        """Let ``seconds`` pass on the driver's clock while its motions run (default:
        ``wait_until_idle(seconds)``, which a lock-step simulator advances its world in)."""
        driver.wait_until_idle(seconds)

    @pytest.fixture
    def driver(self, make_driver: Callable[[], RobotDriver]) -> Iterator[RobotDriver]:
        """A connected driver from ``make_driver``, closed after the check."""
        drv = make_driver()
        drv.connect()
        try:
            yield drv
        finally:
            with contextlib.suppress(Exception):
                drv.close()

    def _limits(self, driver: RobotDriver, joint: str) -> tuple[float, float]:
        limits = driver.joint_limits()
        self.expect(joint in limits, f"the driver claims no {joint!r} joint (joint_limits: "
                    f"{sorted(limits)}); set the class's joint attributes to one it has")
        lo, hi = limits[joint]
        return float(lo), float(hi)

    def _long_move(self, driver: RobotDriver) -> tuple[float, float]:
        """Command most of the motion joint's range; return (start, target)."""
        j = self.motion_joint
        lo, hi = self._limits(driver, j)
        start = float(driver.state().positions[j])
        target = lo + 0.8 * (hi - lo) if start < (lo + hi) / 2 else lo + 0.2 * (hi - lo)
        driver.move_to(j, target)  # type: ignore[arg-type]
        return start, target

    def test_joints_are_known_and_reported(self, driver: RobotDriver) -> None:
        """The joints a driver claims in joint_limits() are known joints (lift, arm, base,
        wrist_yaw, gripper), and state() reports a position and an effort for each."""
        claimed = set(driver.joint_limits())
        self.expect(bool(claimed), "joint_limits() is empty")
        unknown = claimed - set(JOINTS)
        self.expect(not unknown, f"unknown joint name(s) {sorted(unknown)}; joints are {JOINTS}")
        st = driver.state()
        for what, values in (("positions", st.positions), ("efforts", st.efforts)):
            missing = claimed - set(values)
            self.expect(not missing, f"state().{what} lacks {sorted(missing)}")
            bad = {j: v for j, v in values.items() if not math.isfinite(v)}
            self.expect(not bad, f"state().{what} not finite: {bad}")

    def test_units_are_si(self, driver: RobotDriver) -> None:
        """Positions and limits are SI: metres for lift, arm, base and the gripper's aperture,
        radians for wrist_yaw, within the joint's limits; effort limits are fractions in
        (0, 1]; the state's timestamp is finite seconds."""
        st = driver.state()
        self.expect(math.isfinite(st.timestamp), f"state().timestamp is {st.timestamp}")
        for j, (lo, hi) in driver.joint_limits().items():
            self.expect(lo < hi, f"{j}: limits ({lo}, {hi}) are not low < high")
            span = SI_SPAN.get(j)
            if span is not None:
                self.expect(hi - lo <= span, f"{j}: a range of {hi - lo:g} is not SI "
                            f"(at most {span:g} {'rad' if j == 'wrist_yaw' else 'm'})")
            pos = st.positions.get(j)
            if pos is not None and math.isfinite(hi - lo):
                slack = 0.05 * (hi - lo)
                self.expect(lo - slack <= pos <= hi + slack,
                            f"{j}: position {pos:g} lies outside its limits ({lo:g}, {hi:g})")
        bad = {j: f for j, f in driver.effort_limits().items() if not 0 < f <= 1}
        self.expect(not bad, f"effort_limits() are not fractions in (0, 1]: {bad}")

    def test_unknown_joint_refused(self, driver: RobotDriver) -> None:
        """A joint name the driver does not know is refused with InvalidInputError, a
        vpec_skills error that names it, by move_to, move_by and set_effort_limit."""
        for name, call in (
            ("move_to", lambda: driver.move_to("elbow", 0.0)),  # type: ignore[arg-type]
            ("move_by", lambda: driver.move_by("elbow", 0.0)),  # type: ignore[arg-type]
            ("set_effort_limit", lambda: driver.set_effort_limit("elbow", 0.5)),  # type: ignore[arg-type]
        ):
            exc = self.refused(call, f"{name}('elbow', ...)")
            self.expect("elbow" in str(exc), f"{name}: the message does not name the joint: {exc}")

    def test_bad_targets_and_limits_refused(self, driver: RobotDriver) -> None:
        """A non-finite target, and an effort limit outside (0, 1], are refused with
        InvalidInputError, and a refused limit leaves the active ones as they were."""
        j = self.motion_joint
        self._limits(driver, j)
        before = driver.effort_limits()
        self.refused(lambda: driver.move_to(j, math.nan), f"move_to({j!r}, nan)")  # type: ignore[arg-type]
        self.refused(lambda: driver.move_by(j, math.inf), f"move_by({j!r}, inf)")  # type: ignore[arg-type]
        for frac in (0.0, 1.5, -0.2, math.nan):
            self.refused(lambda f=frac: driver.set_effort_limit(j, f),  # type: ignore[misc, arg-type]
                         f"set_effort_limit({j!r}, {frac})")
        self.expect(driver.effort_limits() == before,
                    f"refused limits changed effort_limits(): {before} -> {driver.effort_limits()}")

    @motion
    def test_move_does_not_block(self, driver: RobotDriver) -> None:
        """move_to() returns at once: right after it the joint has covered less than half of a
        long move, which runs while the caller reads frames."""
        self.require_motion(driver)
        try:
            start, target = self._long_move(driver)
            now = float(driver.state().positions[self.motion_joint])
        finally:
            driver.stop()
        self.expect(abs(target - now) > 0.5 * abs(target - start),
                    f"move_to({self.motion_joint!r}, {target:.3f}) from {start:.3f} returned with "
                    f"the joint at {now:.3f}: it waited for the motion")

    @motion
    def test_wait_until_idle_honours_its_timeout(self, driver: RobotDriver) -> None:
        """wait_until_idle(timeout) returns after at most about timeout seconds of the
        driver's clock, False while the motion still runs; it never waits for a long motion
        to end."""
        self.require_motion(driver)
        timeout = self.idle_timeout
        try:
            self._long_move(driver)
            t0 = driver.state().timestamp
            answer = _call_bounded(lambda: driver.wait_until_idle(timeout))
            st = driver.state()
        finally:
            driver.stop()
        self.expect(answer is not _HUNG, f"wait_until_idle({timeout}) did not return within "
                    f"{HANG_S:.0f} s of wall time")
        waited = st.timestamp - t0
        slack = max(0.5, timeout)
        self.expect(waited <= timeout + slack, f"wait_until_idle({timeout}) took {waited:.2f} s "
                    "of the driver's clock")
        self.expect(answer is (not st.moving), f"wait_until_idle returned {answer!r} while "
                    f"state().moving is {st.moving}")

    @motion
    def test_wait_until_idle_reports_the_end(self, driver: RobotDriver) -> None:
        """wait_until_idle returns True once the queued motions have finished, and state()
        then says the robot is not moving."""
        self.require_motion(driver)
        j = self.motion_joint
        lo, hi = self._limits(driver, j)
        start = float(driver.state().positions[j])
        step = 0.05 * (hi - lo)
        target = start + step if start + step <= hi else start - step
        try:
            driver.move_to(j, target)  # type: ignore[arg-type]
            answer = _call_bounded(lambda: driver.wait_until_idle(self.press_time))
            st = driver.state()
        finally:
            driver.stop()
        self.expect(answer is True, f"wait_until_idle({self.press_time}) after a move of "
                    f"{step:.3f} returned {answer!r}")
        self.expect(not st.moving, "state().moving is still True after wait_until_idle")

    def test_stop_is_idempotent(self, driver: RobotDriver) -> None:
        """stop() may be called again and again on a connected robot: it never raises."""
        for i in range(3):
            try:
                driver.stop()
            except Exception as exc:
                self.broken(f"stop() call {i + 1} raised {type(exc).__name__}: {exc}")

    def test_stop_before_connect(self, make_driver: Callable[[], RobotDriver]) -> None:
        """stop() never raises before connect(): a new, unconnected driver takes it quietly
        (a skill's clean-up may stop a robot that never came up)."""
        drv = make_driver()
        try:
            drv.stop()
        except Exception as exc:
            self.broken(f"stop() before connect() raised {type(exc).__name__}: {exc}")
        finally:
            with contextlib.suppress(Exception):
                drv.close()

    def test_use_before_connect_is_a_typed_error(
        self, make_driver: Callable[[], RobotDriver]
    ) -> None:
        """Reading or commanding an unconnected driver works or raises a vpec_skills error
        (DriverError), never another exception."""
        drv = make_driver()
        try:
            for name, call in (("state()", drv.state), ("joint_limits()", drv.joint_limits)):
                try:
                    call()
                except VpecError:
                    pass
                except Exception as exc:
                    self.broken(f"{name} before connect() raised {type(exc).__name__}: {exc}")
        finally:
            with contextlib.suppress(Exception):
                drv.close()

    def test_close_stops(self, driver: RobotDriver) -> None:
        """close() stops the robot (it calls stop()) and may be called twice."""
        drv = driver
        calls: list[int] = []
        real_stop = drv.stop

        def spy() -> None:
            calls.append(1)
            real_stop()

        drv.stop = spy  # type: ignore[method-assign]
        try:
            drv.close()
            drv.close()
        except Exception as exc:
            self.broken(f"close() raised {type(exc).__name__}: {exc}")
        self.expect(bool(calls), "close() did not call stop()")

    def _press_until_trip(self, driver: RobotDriver) -> str:
        """Press ``press_joint`` under a low effort limit; return how the trip showed."""
        j = self.press_joint
        lo, hi = self._limits(driver, j)
        driver.set_effort_limit(j, self.press_fraction)  # type: ignore[arg-type]
        driver.move_to(j, lo if self.press_direction < 0 else hi)  # type: ignore[arg-type]
        waited = 0.0
        while waited < self.press_time:
            try:
                self.advance(driver, 0.5)
                st = driver.state()
            except DriverFault as exc:
                return f"{type(exc).__name__}: {exc}"
            tripped = sorted(f for f in st.faults if "effort" in f)
            if tripped:
                return ", ".join(tripped)
            if not st.moving:
                break
            waited += 0.5
        self.broken(f"pressing {j} toward {'low' if self.press_direction < 0 else 'high'} under "
                    f"an effort limit of {self.press_fraction} tripped nothing; state().faults "
                    f"{sorted(driver.state().faults)} (is there an obstacle in the way?)")

    @motion
    def test_effort_limit_trips(self, driver: RobotDriver) -> None:
        """An effort past the limit set with set_effort_limit trips: the driver reports an
        effort fault in state().faults or raises a DriverFault."""
        self.require_motion(driver)
        try:
            self._press_until_trip(driver)
        finally:
            with contextlib.suppress(Exception):
                driver.stop()

    @motion
    def test_stop_after_a_fault(self, driver: RobotDriver) -> None:
        """stop() never raises after a fault, and state() still answers (or raises a
        DriverFault)."""
        self.require_motion(driver)
        self._press_until_trip(driver)
        for i in range(2):
            try:
                driver.stop()
            except Exception as exc:
                self.broken(f"stop() call {i + 1} after the fault raised "
                            f"{type(exc).__name__}: {exc}")
        try:
            driver.state()
        except DriverFault:
            pass
        except Exception as exc:
            self.broken(f"state() after the fault raised {type(exc).__name__}: {exc}")


_HUNG = object()


def _call_bounded(call: Callable[[], Any]) -> Any:
    """``call()``'s answer, or ``_HUNG`` if it has not returned after :data:`HANG_S` of wall
    time (the call is left running on a daemon thread). Errors are re-raised."""
    box: list[Any] = []

    def target() -> None:
        try:
            box.append(("ok", call()))
        except BaseException as exc:
            box.append(("err", exc))

    th = threading.Thread(target=target, daemon=True, name="vpec-contract-call")
    th.start()
    th.join(HANG_S)
    if not box:
        return _HUNG
    kind, value = box[0]
    if kind == "err":
        raise value
    return value


# --------------------------------------------------------------------------------- cameras


@dataclasses.dataclass(frozen=True)
class ColourReference:
    """A pixel whose colour the author knows, to tell RGB from BGR.

    Attributes:
        pixel: (u, v) in pixels; a 3 x 3 patch around it is averaged.
        rgb: its colour, red-green-blue, with one channel clearly the largest.
    """

    pixel: tuple[int, int]
    rgb: tuple[int, int, int]


class CameraContract(Contract):
    """The rules of a :class:`~vpec_skills.interfaces.Camera`.

    Fixture to give: ``camera``, an open camera (each check reads :attr:`frames_to_read`
    frames). Set :attr:`colour_reference` to check the channel order.
    """

    frames_to_read: ClassVar[int] = 4
    colour_reference: ClassVar[ColourReference | None] = None

    def _frames(self, camera: Camera) -> list[Frame]:
        out = []
        for i in range(self.frames_to_read):
            f = camera.read()
            self.expect(isinstance(f, Frame), f"read() {i + 1} gave a {type(f).__name__}, not "
                        "a vpec_skills.types.Frame")
            out.append(f)
        return out

    def test_frames_are_rgb_uint8(self, camera: Camera) -> None:
        """read() gives a Frame: a uint8 image of shape (H, W, 3) and a finite timestamp (s)."""
        for f in self._frames(camera):
            img = f.image
            self.expect(img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3,
                        f"image of dtype {img.dtype}, shape {img.shape}")
            self.expect(math.isfinite(f.timestamp), f"timestamp {f.timestamp}")

    def test_colours_are_rgb(self, camera: Camera) -> None:
        """Frames are RGB, not BGR: a pixel of known colour reads with the same channel
        largest (OpenCV gives BGR: convert)."""
        ref = self.colour_reference
        if ref is None:
            pytest.skip("no colour_reference given: set one to check the channel order")
        f = self._frames(camera)[-1]
        u, v = ref.pixel
        patch = f.image[max(v - 1, 0): v + 2, max(u - 1, 0): u + 2].reshape(-1, 3)
        seen = tuple(int(c) for c in patch.mean(axis=0).round())
        want = int(np.argmax(ref.rgb))
        got = int(np.argmax(seen))
        self.expect(got == want, f"pixel {ref.pixel} reads {seen} (RGB), expected about "
                    f"{ref.rgb}: the channels look swapped")

    def test_frame_size_is_constant(self, camera: Camera) -> None:
        """Every frame has the size of the first."""
        sizes = [f.size for f in self._frames(camera)]
        self.expect(len(set(sizes)) == 1, f"frame sizes (W, H) change: {sizes}")

    def test_timestamps_go_forward(self, camera: Camera) -> None:
        """Timestamps only go forward: each frame's is later than the one before (read()
        blocks until the next frame)."""
        ts = [f.timestamp for f in self._frames(camera)]
        back = [(a, b) for a, b in itertools.pairwise(ts) if not b > a]
        self.expect(not back, f"timestamps {ts} do not increase at {back}")

    def test_intrinsics_fit_the_frame(self, camera: Camera) -> None:
        """Intrinsics, where a frame carries them with a size, are for the frame's size."""
        f = self._frames(camera)[0]
        k = f.intrinsics
        if k is None or not (k.width and k.height):
            pytest.skip("the frames carry no intrinsics with a size")
        self.expect((k.width, k.height) == f.size,
                    f"intrinsics for {k.width} x {k.height}, frame {f.size[0]} x {f.size[1]}")


# ------------------------------------------------------------------------------ estimators


def _pressure_mismatch(a: PressureImage, b: PressureImage) -> str | None:
    if a.pressure.shape != b.pressure.shape:
        return f"shapes {a.pressure.shape} and {b.pressure.shape}"
    scale = max(1.0, float(np.nanmax(np.abs(a.pressure))))
    diff = float(np.nanmax(np.abs(a.pressure - b.pressure)))
    if diff > 1e-3 * scale:
        return f"pressure differs by up to {diff:.4g} Pa (peak {scale:.4g} Pa)"
    return None


class EstimatorContract(Contract):
    """The rules of a :class:`~vpec_skills.interfaces.PressureEstimator`.

    Fixtures to give: ``estimator`` (open) and ``frames`` (two or more frames with a
    homography, of the kind it estimates). ``reference_press`` may give a frame of a known
    press and its force (N) to check the unit.
    """

    @pytest.fixture
    def reference_press(self) -> tuple[Frame, float] | None:
        """A frame of a known press and its true force (N); None skips the unit check."""
        return None

    def test_pressure_at_the_frame_size(
        self, estimator: PressureEstimator, frames: Sequence[Frame]
    ) -> None:
        """estimate(frame) gives a PressureImage of the frame's own size (H, W), finite, with
        the frame's homography and timestamp."""
        self.expect(len(frames) >= 1, "the frames fixture gave no frame")
        for f in frames:
            p = estimator.estimate(f)
            self.expect(isinstance(p, PressureImage), f"estimate gave a {type(p).__name__}")
            w, h = f.size
            self.expect(p.pressure.shape == (h, w),
                        f"pressure of shape {p.pressure.shape} for a frame of (H, W) {(h, w)}")
            self.expect(bool(np.isfinite(p.pressure).all()), "pressure has NaN or infinity")
            self.expect(p.timestamp == f.timestamp,
                        f"timestamp {p.timestamp} for a frame of {f.timestamp}")
            if f.homography is not None:
                self.expect(bool(np.allclose(p.homography, f.homography)),
                            "the estimate's homography is not the frame's")

    def test_pressure_in_pascal(
        self, estimator: PressureEstimator, reference_press: tuple[Frame, float] | None
    ) -> None:
        """Pressure is in Pa: on a frame of a known press, the force it adds up to (pressure
        times pixel area) is within a factor of 10 of the true force (N)."""
        if reference_press is None:
            pytest.skip("no reference_press given: a frame of a known press checks the unit")
        frame, force = reference_press
        got = estimator.estimate(frame).force
        lo, hi = force / UNIT_FACTOR, force * UNIT_FACTOR
        self.expect(lo <= got <= hi, f"a press of {force:.3g} N reads {got:.4g} N (Pa times "
                    f"m^2): not Pa (kPa reads 1000 times low)")

    def test_frame_without_homography_refused(
        self, estimator: PressureEstimator, frames: Sequence[Frame]
    ) -> None:
        """A frame without a homography is refused with an InvalidInputError that names the
        homography: without it there are no pixel areas, so no force."""
        bare = dataclasses.replace(frames[0], homography=None)
        exc = self.refused(lambda: estimator.estimate(bare), "estimate(a frame without homography)")
        self.expect("homography" in str(exc).lower(), f"the message does not say why: {exc}")

    def test_batch_equals_repeated_estimate(
        self, estimator: PressureEstimator, frames: Sequence[Frame]
    ) -> None:
        """estimate_batch(frames) equals [estimate(f) for f in frames], in order (an empty
        batch gives an empty list)."""
        one = [estimator.estimate(f) for f in frames]
        many = estimator.estimate_batch(list(frames))
        self.expect(len(many) == len(frames), f"{len(frames)} frames gave {len(many)} estimates")
        for i, (a, b) in enumerate(zip(one, many, strict=True)):
            why = _pressure_mismatch(a, b)
            self.expect(why is None, f"frame {i}: estimate and estimate_batch differ: {why}")
        self.expect(estimator.estimate_batch([]) == [], "estimate_batch([]) is not []")


# ------------------------------------------------------------------------------- detectors


class DetectorContract(Contract):
    """The rules of an :class:`~vpec_skills.interfaces.ObjectDetector`.

    Fixtures to give: ``detector`` (open), ``empty_frame`` (a frame of the empty table) and
    ``object_frame`` (a frame showing objects; two or more check the order), either may be
    None to skip its checks.
    """

    @pytest.fixture
    def object_frame(self) -> Frame | None:
        """A frame showing objects (two or more check that the list is best first)."""
        return None

    @pytest.fixture
    def empty_frame(self) -> Frame | None:
        """A frame of the empty table."""
        return None

    def _detect(self, detector: ObjectDetector, frame: Frame | None, what: str) -> list[Any]:
        if frame is None:
            pytest.skip(f"no {what} given")
        out = detector.detect(frame)
        self.expect(isinstance(out, list), f"detect() gave a {type(out).__name__}, not a list")
        bad = [type(d).__name__ for d in out if not isinstance(d, Detection)]
        self.expect(not bad, f"detect() listed {bad}, not vpec_skills.types.Detection")
        return out

    def test_detections_are_well_formed(
        self, detector: ObjectDetector, object_frame: Frame | None
    ) -> None:
        """detect() gives a list of Detection: a score in [0, 1], a centroid (u, v) inside
        the frame, and a box and mask, where given, of the frame's size."""
        dets = self._detect(detector, object_frame, "object_frame")
        assert object_frame is not None
        w, h = object_frame.size
        for i, d in enumerate(dets):
            self.expect(0.0 <= d.score <= 1.0, f"detection {i}: score {d.score}")
            u, v = d.centroid
            self.expect(-0.5 <= u <= w - 0.5 and -0.5 <= v <= h - 0.5,
                        f"detection {i}: centroid {d.centroid} outside a {w} x {h} frame")
            if d.mask is not None:
                self.expect(d.mask.shape == (h, w), f"detection {i}: mask {d.mask.shape}")
            if d.box is not None:
                u0, v0, u1, v1 = d.box
                self.expect(u0 <= u1 and v0 <= v1, f"detection {i}: box {d.box}")

    def test_best_first(self, detector: ObjectDetector, object_frame: Frame | None) -> None:
        """The list is best first: scores never increase along it."""
        dets = self._detect(detector, object_frame, "object_frame")
        if len(dets) < 2:
            pytest.skip(f"the object_frame gives {len(dets)} detection(s); the order needs two")
        scores = [d.score for d in dets]
        self.expect(all(a >= b for a, b in itertools.pairwise(scores)),
                    f"scores {scores} are not best first")

    def test_empty_table_gives_an_empty_list(
        self, detector: ObjectDetector, empty_frame: Frame | None
    ) -> None:
        """A frame of the empty table gives an empty list (not None, not a guess)."""
        dets = self._detect(detector, empty_frame, "empty_frame")
        self.expect(dets == [], f"the empty table gave {len(dets)} detection(s): "
                    f"{[(d.label, d.centroid, d.score) for d in dets]}")

    def test_describe_is_words(self, detector: ObjectDetector) -> None:
        """describe() says in words what the detector looks for: a non-empty string."""
        text = detector.describe()
        self.expect(isinstance(text, str) and bool(text.strip()), f"describe() gave {text!r}")


# --------------------------------------------------------------------------------- sensors

PITCH_M = (1e-4, 0.05)
"""Taxel pitches (m) a planar pressure sensor can have: 0.1-50 mm; a pitch in mm is off."""


class SensorContract(Contract):
    """The rules of a :class:`~vpec_skills.interfaces.PressureSensor`.

    Fixture to give: ``sensor`` (open). ``reference_force`` may give the true force (N) its
    next frames show, to check the unit.
    """

    frames_to_read: ClassVar[int] = 3

    @pytest.fixture
    def reference_force(self) -> float | None:
        """The true force (N) on the sensor now; None skips the unit check."""
        return None

    def _frames(self, sensor: PressureSensor) -> list[SensorFrame]:
        out = []
        for i in range(self.frames_to_read):
            f = sensor.read()
            self.expect(isinstance(f, SensorFrame), f"read() {i + 1} gave a "
                        f"{type(f).__name__}, not a vpec_skills.types.SensorFrame")
            out.append(f)
        return out

    def test_frames_are_a_pressure_grid(self, sensor: PressureSensor) -> None:
        """read() gives a SensorFrame: a finite 2-D pressure grid (Pa), a pitch in metres
        (0.1 to 50 mm) and a finite timestamp (s)."""
        for f in self._frames(sensor):
            p = np.asarray(f.pressure)
            self.expect(p.ndim == 2 and p.size > 0, f"pressure of shape {p.shape}")
            self.expect(bool(np.isfinite(p).all()), "pressure has NaN or infinity")
            self.expect(PITCH_M[0] <= f.pitch <= PITCH_M[1],
                        f"pitch {f.pitch:g} is not metres between {PITCH_M[0]} and {PITCH_M[1]}")
            self.expect(math.isfinite(f.timestamp), f"timestamp {f.timestamp}")

    def test_timestamps_never_go_back(self, sensor: PressureSensor) -> None:
        """Timestamps never go back from one read to the next."""
        ts = [f.timestamp for f in self._frames(sensor)]
        back = [(a, b) for a, b in itertools.pairwise(ts) if b < a]
        self.expect(not back, f"timestamps {ts} go back at {back}")

    def test_force_in_newtons(self, sensor: PressureSensor, reference_force: float | None) -> None:
        """Pressure is in Pa: under a known press, the frame's force (pressure times the
        pitch squared) is within a factor of 10 of the true force (N)."""
        if reference_force is None:
            pytest.skip("no reference_force given: a known press checks the unit")
        got = self._frames(sensor)[-1].force
        lo, hi = reference_force / UNIT_FACTOR, reference_force * UNIT_FACTOR
        self.expect(lo <= got <= hi, f"a press of {reference_force:.3g} N reads {got:.4g} N")


# ---------------------------------------------------------------------------------- skills


class _Calls:
    """Records the motion commands and stops a driver gets, by wrapping its methods."""

    MOTION = ("move_to", "move_by", "set_velocity")

    def __init__(self, driver: RobotDriver) -> None:
        self.log: list[str] = []
        for name in (*self.MOTION, "stop"):
            setattr(driver, name, self._wrap(name, getattr(driver, name)))

    def _wrap(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def recorded(*args: Any, **kwargs: Any) -> Any:
            self.log.append(name)
            return fn(*args, **kwargs)

        return recorded

    @property
    def moved(self) -> bool:
        """Whether any motion was commanded."""
        return any(n in self.MOTION for n in self.log)

    def stopped_last(self) -> bool:
        """Whether a stop came after the last motion command."""
        last_move = max((i for i, n in enumerate(self.log) if n in self.MOTION), default=-1)
        last_stop = max((i for i, n in enumerate(self.log) if n == "stop"), default=-1)
        return last_stop > last_move


class _Fail:
    """Makes ``obj.method`` raise ``exc`` from its ``after``-th call on."""

    def __init__(self, obj: object, method: str, exc: BaseException, after: int = 3) -> None:
        real = getattr(obj, method)
        count = [0]

        def failing(*args: Any, **kwargs: Any) -> Any:
            count[0] += 1
            if count[0] >= after:
                raise exc
            return real(*args, **kwargs)

        setattr(obj, method, failing)


class SkillContract(Contract):
    """The rules of a :class:`~vpec_skills.skills.skill.Skill`.

    Fixtures to give: ``make_skill``, a callable that builds the skill from keyword
    parameters (``safety=`` among them), and ``skill_context``, a new
    :class:`~vpec_skills.skills.context.SkillContext` for each check. :attr:`bad_params`
    lists parameter sets that must be refused.
    """

    bad_params: ClassVar[Sequence[dict[str, Any]]] = ({"no_such_parameter": 1.0},)
    """Keyword parameter sets the skill must refuse."""
    max_ticks: ClassVar[int] = 5000
    """Ticks after which a run that has not ended counts as never ending."""

    def _run(self, skill: Skill[Any], ctx: SkillContext) -> SkillResult:
        skill.start(ctx)
        for _ in range(self.max_ticks):
            if skill.tick() is not Status.RUNNING:
                break
        else:
            skill.cancel()
            self.broken(f"{skill.name} still ran after {self.max_ticks} ticks")
        res = skill.result
        self.expect(isinstance(res, SkillResult), f"the run ended with result {res!r}")
        assert res is not None
        return res

    def _ended(self, res: SkillResult, calls: _Calls, status: Status,
               reasons: Sequence[Reason]) -> None:
        self.expect(res.status is status and res.reason in reasons,
                    f"ended {res.status}/{res.reason} ({res.message}); expected {status}/"
                    f"{' or '.join(str(r) for r in reasons)}")
        self.expect(calls.stopped_last(), f"the robot was not stopped after its last command "
                    f"(driver calls: {calls.log[-6:]})")

    def test_a_run_ends_in_a_typed_result(
        self, make_skill: Callable[..., Skill[Any]], skill_context: SkillContext
    ) -> None:
        """A run ends in a SkillResult with a terminal status (SUCCEEDED, FAILED or
        CANCELLED), a Reason and a message, and the robot stopped after its last command."""
        self.require_motion(skill_context.driver)
        calls = _Calls(skill_context.driver)
        res = self._run(make_skill(), skill_context)
        self.expect(res.status.done, f"ended with status {res.status}")
        self.expect(isinstance(res.reason, Reason), f"reason {res.reason!r} is not a Reason")
        self.expect(isinstance(res.message, str) and bool(res.message), "no message")
        self.expect(calls.stopped_last(), f"the robot was not stopped after its last command "
                    f"(driver calls: {calls.log[-6:]})")

    def test_timeout_stops(
        self, make_skill: Callable[..., Skill[Any]], skill_context: SkillContext
    ) -> None:
        """A run past its Safety timeout ends FAILED with Reason.TIMEOUT and the robot
        stopped."""
        self.require_motion(skill_context.driver)
        calls = _Calls(skill_context.driver)
        res = self._run(make_skill(safety=Safety(timeout=0.05)), skill_context)
        self._ended(res, calls, Status.FAILED, [Reason.TIMEOUT])

    def test_camera_failure_stops(
        self, make_skill: Callable[..., Skill[Any]], skill_context: SkillContext
    ) -> None:
        """A camera that fails mid-run (CameraError) ends the run FAILED with
        Reason.CAMERA_ERROR and the robot stopped; the error does not escape."""
        self.require_motion(skill_context.driver)
        calls = _Calls(skill_context.driver)
        _Fail(skill_context.camera, "read", CameraError("the contract unplugged the camera"))
        res = self._run(make_skill(), skill_context)
        self._ended(res, calls, Status.FAILED, [Reason.CAMERA_ERROR])

    def test_driver_fault_stops(
        self, make_skill: Callable[..., Skill[Any]], skill_context: SkillContext
    ) -> None:
        """A driver fault mid-run (a DriverFault from state()) ends the run FAILED with
        Reason.DRIVER_ERROR or EFFORT_LIMIT and the robot stopped."""
        self.require_motion(skill_context.driver)
        calls = _Calls(skill_context.driver)
        _Fail(skill_context.driver, "state", DriverFault("the contract's fault", frozenset()))
        res = self._run(make_skill(), skill_context)
        self._ended(res, calls, Status.FAILED, [Reason.DRIVER_ERROR, Reason.EFFORT_LIMIT])

    def test_a_crash_is_contained(
        self, make_skill: Callable[..., Skill[Any]], skill_context: SkillContext
    ) -> None:
        """An unexpected exception (a bug) mid-run ends the run FAILED with
        Reason.INTERNAL_ERROR and the robot stopped, instead of crashing the process."""
        self.require_motion(skill_context.driver)
        calls = _Calls(skill_context.driver)
        _Fail(skill_context.camera, "read", RuntimeError("the contract's bug"))
        res = self._run(make_skill(), skill_context)
        self._ended(res, calls, Status.FAILED, [Reason.INTERNAL_ERROR])

    def test_ctrl_c_stops(
        self, make_skill: Callable[..., Skill[Any]], skill_context: SkillContext
    ) -> None:
        """Ctrl-C (KeyboardInterrupt) mid-run stops the robot and ends the run CANCELLED with
        Reason.INTERRUPTED; the interrupt then goes on to the caller."""
        self.require_motion(skill_context.driver)
        calls = _Calls(skill_context.driver)
        _Fail(skill_context.camera, "read", KeyboardInterrupt())
        skill = make_skill()
        with pytest.raises(KeyboardInterrupt):
            self._run(skill, skill_context)
        res = skill.result
        self.expect(res is not None, "no result after Ctrl-C")
        assert res is not None
        self._ended(res, calls, Status.CANCELLED, [Reason.INTERRUPTED])

    def test_cancel_stops(
        self, make_skill: Callable[..., Skill[Any]], skill_context: SkillContext
    ) -> None:
        """cancel() ends a running skill CANCELLED with the robot stopped; cancel() again, or
        on a skill never started, does nothing."""
        self.require_motion(skill_context.driver)
        idle = make_skill()
        idle.cancel()
        self.expect(idle.status is Status.IDLE, f"cancel() before start left {idle.status}")
        calls = _Calls(skill_context.driver)
        skill = make_skill()
        skill.start(skill_context)
        for _ in range(3):
            skill.tick()
        if skill.status is not Status.RUNNING:
            pytest.skip(f"{skill.name} ended within 3 ticks; nothing to cancel")
        skill.cancel()
        self.expect(skill.result is not None, "cancel() left no result")
        assert skill.result is not None
        self._ended(skill.result, calls, Status.CANCELLED, [Reason.CANCELLED])
        first = skill.result
        skill.cancel()
        self.expect(skill.result is first, "a second cancel() changed the result")

    def test_bad_params_are_a_clear_error(
        self, make_skill: Callable[..., Skill[Any]], skill_context: SkillContext
    ) -> None:
        """Bad parameters are a clear error: an InvalidInputError naming the problem when the
        skill is built, or a run that ends FAILED with Reason.BAD_INPUT before the robot
        moves."""
        for params in self.bad_params:
            try:
                skill = make_skill(**params)
            except InvalidInputError as exc:
                self.expect(bool(str(exc).strip()), f"{params}: refused with an empty message")
                continue
            except Exception as exc:
                self.broken(f"{params}: raised {type(exc).__name__}: {exc}; expected an "
                            "InvalidInputError")
            calls = _Calls(skill_context.driver)
            skill.start(skill_context)
            res = skill.result
            if res is None:
                skill.cancel()
            self.expect(res is not None and res.reason is Reason.BAD_INPUT,
                        f"{params}: accepted (status {skill.status})")
            self.expect(not calls.moved, f"{params}: the robot moved before the refusal")
