"""The gripper's own force gauge: how hard the fingertips press for how far the lift travels.

Soft fingertips are a spring. Past the height at which they touch a surface, every millimetre
the lift travels down presses them harder by the fingertips' stiffness, so lift travel is a force
sensor once the contact height is known. :class:`Compliance` holds one gripper unit's stiffness
(N/m, against the lift's encoder, so the lift's own sag is folded in), the spread it allows
between the places and poses the unit presses in, and which unit and recording it came from.
Units of one design differ (material, wear): a calibration holds for the unit it was fitted on.

Fit it with :func:`fit_compliance` on a recording of slow presses with a pressure sensor under
the fingertips (``vpec calibrate compliance``); the fused force sense
(:mod:`vpec_skills.fusion`) refines its scale online. The same command closes the gripper on
the pressed sensor at a standing lift (:func:`record_closes`) and fits how much harder the bent
finger presses per unit of gripper effort (:func:`fit_grip_coupling`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from vpec_skills.errors import InvalidInputError

if TYPE_CHECKING:
    from vpec_skills.interfaces import PressureSensor, RobotDriver
    from vpec_skills.types import Joint

FORMAT = "vpec-compliance/1"
MIN_SAMPLES = 20
"""Fewest in-contact samples a fit accepts."""
CONTACT_N = 0.3
"""Force (N) above which a sample counts as pressing (light touches are the spring's toe)."""


@dataclass(frozen=True)
class Compliance:
    """One gripper unit's fingertip spring against lift travel.

    Attributes:
        stiffness: force per metre of lift travel past the contact (N/m).
        spread: how far (fraction) the stiffness may differ between presses of this unit
            (place on the finger, wrist angle, surface); the softest it allows,
            ``stiffness * (1 - spread)``, bounds the lift's travel past first contact.
        residual_std: spread (N) of the fit's residuals.
        gripper: the gripper design ("tendon", "pneumatic").
        unit: which unit it was fitted on (a serial number, the sim's unit index).
        source: what recorded it ("sim sensor", "sensel", ...).
        samples: in-contact samples the fit used.
        grip_coupling: the press (N) the fingertips add per unit of the gripper's effort
            (as its driver reports it) when the gripper closes with the pressed tips held in
            place: the bent finger pushes them down at a constant lift. 0 where the design
            has none (or it is not measured).
        grip_press_effort: the gripper effort a straight press of one newton changes by (the
            pressed fingers splay): that share of an effort change is the spring's press,
            not the bending's.
    """

    stiffness: float
    spread: float = 0.15
    residual_std: float = 0.2
    gripper: str = "tendon"
    unit: str = "unknown"
    source: str = "unknown"
    samples: int = 0
    grip_coupling: float = 0.0
    grip_press_effort: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.stiffness) and self.stiffness > 0):
            raise InvalidInputError(f"stiffness must be positive (N/m), got {self.stiffness}")
        if not 0 <= self.spread < 1:
            raise InvalidInputError(f"spread must lie in [0, 1), got {self.spread}")
        if not (math.isfinite(self.residual_std) and self.residual_std >= 0):
            raise InvalidInputError(f"residual_std must be >= 0 N, got {self.residual_std}")
        for name in ("grip_coupling", "grip_press_effort"):
            if not math.isfinite(getattr(self, name)):
                raise InvalidInputError(f"{name} must be finite, got {getattr(self, name)}")

    @property
    def softest(self) -> float:
        """The softest stiffness (N/m) this calibration allows."""
        return self.stiffness * (1.0 - self.spread)

    def travel_bound(self, max_force: float) -> float:
        """The most lift travel (m) past first contact that keeps the press under
        ``max_force`` N on the softest spring allowed."""
        return float(max_force) / self.softest

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready document (``format`` names the version)."""
        return {"format": FORMAT, **asdict(self)}

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], where: str = "compliance") -> Compliance:
        """Read :meth:`to_dict`'s document; a clear error naming what is wrong."""
        if doc.get("format") != FORMAT:
            raise InvalidInputError(f"{where}: not a {FORMAT} document (format "
                                    f"{doc.get('format')!r})")
        fields = {k: doc[k] for k in cls.__dataclass_fields__ if k in doc}
        if "stiffness" not in fields:
            raise InvalidInputError(f"{where}: no stiffness")
        try:
            return cls(**fields)
        except TypeError as exc:
            raise InvalidInputError(f"{where}: {exc}") from None

    def save(self, path: str | Path) -> Path:
        """Write the calibration as JSON; returns the path."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(self.to_dict(), indent=2) + "\n")
        return p

    @classmethod
    def load(cls, path: str | Path) -> Compliance:
        """Read a calibration written by :meth:`save`; a clear error for a missing or bad file."""
        p = Path(path)
        try:
            doc = json.loads(p.read_text())
        except FileNotFoundError:
            raise InvalidInputError(f"compliance calibration {p} does not exist") from None
        except json.JSONDecodeError as exc:
            raise InvalidInputError(f"compliance calibration {p} is not JSON: {exc}") from None
        if not isinstance(doc, dict):
            raise InvalidInputError(f"compliance calibration {p}: expected a JSON object")
        return cls.from_dict(doc, where=str(p))


def fit_compliance(
    presses: Sequence[tuple[Sequence[float], Sequence[float]]],
    gripper: str = "tendon",
    unit: str = "unknown",
    source: str = "unknown",
    min_spread: float = 0.1,
) -> Compliance:
    """Fit a unit's stiffness on presses of (lift positions, true forces) pairs, one per sample.

    Each press gets its own contact height (the line's zero crossing) and all share one
    stiffness, fitted where the force exceeds :data:`CONTACT_N` on the way down. The spread is
    the largest relative difference of one press's own slope from the shared one, floored at
    ``min_spread``.
    """
    rows: list[tuple[int, float, float]] = []
    for i, (lifts, forces) in enumerate(presses):
        z = np.asarray(lifts, dtype=np.float64)
        f = np.asarray(forces, dtype=np.float64)
        if z.shape != f.shape:
            raise InvalidInputError(f"press {i}: {z.size} lift positions for {f.size} forces")
        keep = np.isfinite(z) & np.isfinite(f) & (f > CONTACT_N)
        rows.extend((i, float(a), float(b)) for a, b in zip(z[keep], f[keep], strict=True))
    if len(rows) < MIN_SAMPLES:
        raise InvalidInputError(
            f"{len(rows)} pressing samples (force over {CONTACT_N} N); a fit needs "
            f"{MIN_SAMPLES}: press further or record longer")
    ids = sorted({r[0] for r in rows})
    col = {p: j for j, p in enumerate(ids)}
    a = np.zeros((len(rows), 1 + len(ids)))
    y = np.zeros(len(rows))
    for n, (p, lift, force) in enumerate(rows):
        a[n, 0] = -lift
        a[n, 1 + col[p]] = 1.0
        y[n] = force
    sol, *_ = np.linalg.lstsq(a, y, rcond=None)
    k = float(sol[0])
    if not k > 0:
        raise InvalidInputError(f"the force does not grow as the lift comes down (fit {k:.0f} "
                                "N/m): are lift and force from the same presses?")
    resid = y - a @ sol
    slopes = []
    for p in ids:
        sel = [n for n, r in enumerate(rows) if r[0] == p]
        zs = np.array([rows[n][1] for n in sel])
        if len(sel) >= 5 and np.ptp(zs) > 1e-4:
            slopes.append(-float(np.polyfit(zs, y[sel], 1)[0]))
    dev = max((abs(s / k - 1.0) for s in slopes), default=0.0)
    return Compliance(stiffness=k, spread=float(min(0.5, max(min_spread, dev))),
                      residual_std=float(np.std(resid)), gripper=gripper, unit=str(unit),
                      source=source, samples=len(rows))


def _move(driver: RobotDriver, joint: Joint, delta: float) -> None:
    driver.move_by(joint, delta)
    driver.wait_until_idle(2.0)


def _lift(driver: RobotDriver) -> float:
    z = driver.state().positions.get("lift")
    if z is None:
        raise InvalidInputError("the driver reports no lift position")
    return float(z)


def _touch_down(driver: RobotDriver, sensor: PressureSensor) -> None:
    """Come down in 1 mm steps until the sensor feels the fingertips, then back off 1 mm."""
    start = _lift(driver)
    while sensor.read().force < CONTACT_N / 6:
        if start - _lift(driver) > 0.2:
            raise InvalidInputError("no touch within 20 cm of lowering: is the sensor under "
                                    "the fingertips?")
        _move(driver, "lift", -0.001)
    _move(driver, "lift", 0.001)


def _next_place(driver: RobotDriver, i: int, n: int, spacing: float) -> None:
    """Lift 5 mm clear and, unless ``i`` was the last of ``n``, move the arm ``spacing`` m,
    alternately out and back."""
    _move(driver, "lift", 0.005)
    if i + 1 < n:
        driver.move_by("arm", spacing if i % 2 == 0 else -spacing)
        driver.wait_until_idle(5.0)


def record_presses(
    driver: RobotDriver,
    sensor: PressureSensor,
    presses: int = 6,
    max_force: float = 6.0,
    step: float = 1e-4,
    spacing: float = 0.01,
    on_press: Callable[[int], None] | None = None,
) -> list[tuple[list[float], list[float]]]:
    """Press the fingertips on a pressure sensor ``presses`` times; (lift, force) per sample.

    Each press comes down in 1 mm steps to the first touch, backs off a millimetre, then
    presses in ``step`` increments (each finished before the sensor is read) until the sensor
    reads ``max_force`` N, and lifts 5 mm clear. Between presses the arm moves ``spacing`` m,
    alternately out and back, so the presses sample more than one place. The robot is stopped
    on every way out.
    """
    out: list[tuple[list[float], list[float]]] = []
    try:
        for i in range(presses):
            _touch_down(driver, sensor)
            zs: list[float] = []
            fs: list[float] = []
            while True:
                _move(driver, "lift", -step)
                f = float(sensor.read().force)
                zs.append(_lift(driver))
                fs.append(f)
                if f >= max_force or len(zs) > 2000:
                    break
            out.append((zs, fs))
            _next_place(driver, i, presses, spacing)
            if on_press is not None:
                on_press(i)
    finally:
        driver.stop()
    return out


@dataclass(frozen=True)
class CloseRecord:
    """One close on a pressed sensor at a standing lift, sample by sample (SI units).

    Attributes:
        lift: lift encoder positions (m).
        force: the sensor's total force (N).
        effort: the gripper's effort, as its driver reports it.
        closing: False for the samples of the press before the close, True for the close's.
    """

    lift: tuple[float, ...]
    force: tuple[float, ...]
    effort: tuple[float, ...]
    closing: tuple[bool, ...]


def record_closes(
    driver: RobotDriver,
    sensor: PressureSensor,
    closes: int = 2,
    press: float = 3.0,
    max_force: float = 12.0,
    step: float = 0.002,
    spacing: float = 0.01,
    on_close: Callable[[int], None] | None = None,
) -> list[CloseRecord]:
    """Press to ``press`` N, then close the gripper in ``step`` m steps at a standing lift.

    Each close comes down to the first touch, presses in 0.1 mm steps to ``press`` N, then
    closes (each step finished and read) until the sensor reads ``max_force`` N, the aperture
    stops moving, or it reaches the joint's lower limit; then it opens the gripper and lifts
    5 mm clear. Between closes the arm moves ``spacing`` m, alternately out and back. The
    robot is stopped on every way out.
    """
    out: list[CloseRecord] = []

    def read() -> tuple[float, float, float, float]:
        st = driver.state()
        z, ap = st.positions.get("lift"), st.positions.get("gripper")
        e = st.efforts.get("gripper")
        if z is None or ap is None or e is None:
            raise InvalidInputError("recording closes needs the lift's and the gripper's "
                                    "positions and the gripper's effort; the driver lacks one")
        return float(z), float(ap), float(e), float(sensor.read().force)

    low = driver.joint_limits().get("gripper", (-0.02, 0.05))[0]
    try:
        for i in range(closes):
            read()
            _touch_down(driver, sensor)
            rows: list[tuple[float, float, float, bool]] = []
            while len(rows) < 400:
                _move(driver, "lift", -1e-4)
                z, _, e, f = read()
                rows.append((z, f, e, False))
                if f >= press:
                    break
            last = read()[1]
            while True:
                _move(driver, "gripper", -step)
                z, ap, e, f = read()
                rows.append((z, f, e, True))
                if f >= max_force or ap <= low + step or abs(ap - last) < 0.1 * step:
                    break
                last = ap
            driver.move_to("gripper", 0.045)
            driver.wait_until_idle(5.0)
            lift_, force, effort, closing = zip(*rows, strict=True)
            out.append(CloseRecord(lift_, force, effort, closing))
            _next_place(driver, i, closes, spacing)
            if on_close is not None:
                on_close(i)
    finally:
        driver.stop()
    return out


def fit_grip_coupling(records: Sequence[CloseRecord], stiffness: float) -> tuple[float, float]:
    """The grip coupling and press effort (:class:`Compliance`) from :func:`record_closes`.

    The press effort is the slope of the gripper's effort against the sensor's force over the
    presses (the splaying fingers, sign so that a harder press gives a positive value). Over
    the closes, the press the spring does not explain (the force less ``stiffness`` times the
    lift's travel since the close began) is fitted through the origin on the effort's change
    less the press effort's share of the spring's change.
    """
    if not stiffness > 0:
        raise InvalidInputError(f"stiffness must be positive (N/m), got {stiffness}")
    pf: list[float] = []
    pe: list[float] = []
    grip: list[np.ndarray] = []
    springs: list[np.ndarray] = []
    bent: list[np.ndarray] = []
    for n, r in enumerate(records):
        z, f, e = (np.asarray(v, dtype=np.float64) for v in (r.lift, r.force, r.effort))
        closing = np.asarray(r.closing, dtype=bool)
        pressing = ~closing & (f > CONTACT_N)
        if pressing.sum() < 3:
            raise InvalidInputError(f"close {n}: needs pressing samples before the close")
        if closing.sum() < 3:
            raise InvalidInputError(f"close {n}: the gripper closed fewer than 3 steps on the "
                                    "pressed sensor")
        pf.extend(f[pressing])
        pe.extend(e[pressing])
        start = int(np.argmax(closing))
        z0, e0 = z[start - 1], e[start - 1]
        spring = stiffness * (z0 - z[closing])
        bent.append(f[closing] - f[start - 1] - spring)
        grip.append(e0 - e[closing])
        springs.append(spring)
    a = -float(np.polyfit(np.array(pf), np.array(pe), 1)[0])
    xs = np.concatenate(grip) - a * np.concatenate(springs)
    ys = np.concatenate(bent)
    if float(np.ptp(xs)) <= 0:
        raise InvalidInputError("the gripper's effort did not change while closing: is the "
                                "gripper moving, and does the driver report its effort?")
    c = float(np.dot(xs, ys) / np.dot(xs, xs))
    return c, a
