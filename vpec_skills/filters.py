"""From pressure images to the filtered :class:`~vpec_skills.types.PressureState` skills read.

Per frame: the total force goes through a Kalman filter with state [F, dF/dt] and the measured
dt; the two strongest fingertip peaks feed two 2-D constant-velocity Kalman tracks with
Mahalanobis gating and stable left/right identity; the centre of pressure is computed; contact
switches on and off with hysteresis. A dropped frame (``None``) predicts only. The filter also
reports the rate at which measurements arrive and their latency.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter

from vpec_skills.errors import InvalidInputError
from vpec_skills.pressure import CONTACT_THRESHOLD_PA, centre_of_pressure, find_peaks
from vpec_skills.types import FloatArray, PressureImage, PressureState, Track


@dataclass(frozen=True)
class FilterConfig:
    """Noise models, gates and thresholds of :class:`PressureFilter` (SI units, pixels).

    Attributes:
        force_std: measurement noise of the total force (N) when the estimator reports no
            uncertainty of its own (:attr:`~vpec_skills.types.PressureImage.force_std`), and the
            floor under the one it reports.
        force_gate: innovation gate of the force (Mahalanobis distance, i.e. standard
            deviations of the predicted measurement); a force beyond it is taken for an
            outlier and skipped, unless ``force_gate_frames`` in a row were, which is a real
            change (a touch, a release) and resets the force to the measurement.
        force_gate_frames: outliers in a row after which the force is re-initialised.
        force_accel_std: process noise, white d2F/dt2 (N/s^2); larger = follows faster.
        peak_std: measurement noise of a peak position (px).
        peak_accel_std: process noise of a peak, white acceleration (px/s^2).
        gate: Mahalanobis distance beyond which a peak cannot update a track.
        track_timeout: seconds without a matching peak before a track is dropped.
        partner_timeout: seconds a vanished tip is carried at its last spacing from the other
            tip (0 disables it), so the fingertip mean does not jump when one tip lifts.
        contact_on: filtered force (N) above which contact switches on.
        contact_off: filtered force (N) below which it switches off.
        peak_threshold: minimum blurred pressure (Pa) of a fingertip peak.
        peak_min_distance: minimum distance between the two peaks (px).
        peak_blur: box blur (px) before peak finding.
        nominal_dt: dt used for the very first prediction (s).
    """

    force_std: float = 0.08
    force_gate: float = 4.0
    force_gate_frames: int = 1
    force_accel_std: float = 40.0
    peak_std: float = 1.5
    peak_accel_std: float = 400.0
    gate: float = 5.0
    track_timeout: float = 0.5
    partner_timeout: float = 2.0
    contact_on: float = 0.25
    contact_off: float = 0.12
    peak_threshold: float = CONTACT_THRESHOLD_PA
    peak_min_distance: int = 20
    peak_blur: int = 11
    nominal_dt: float = 1.0 / 30.0

    def __post_init__(self) -> None:
        if self.contact_off > self.contact_on:
            raise InvalidInputError(
                f"contact_off ({self.contact_off} N) must not exceed "
                f"contact_on ({self.contact_on} N)"
            )
        if self.force_gate_frames < 0:
            raise InvalidInputError(
                f"force_gate_frames must be at least 0, got {self.force_gate_frames}")
        for name in ("force_std", "force_gate", "force_accel_std", "peak_std", "peak_accel_std",
                     "gate"):
            if getattr(self, name) <= 0:
                raise InvalidInputError(f"{name} must be positive, got {getattr(self, name)}")


@dataclass
class FilterStats:
    """How the filter's input behaves: measurement rate, latency and drops.

    Attributes:
        rate_hz: measured frames per second of frame time (exponential average).
        latency_s: update time minus frame timestamp of the latest measurement (frame time).
        processing_s: wall-clock seconds the last update took (for benchmarks, not logic).
        frames: measured frames so far.
        dropped: predict-only updates so far.
        rejected_peaks: peaks that fell outside every track's gate.
        rejected_forces: force measurements skipped as outliers by the innovation gate.
        force_innovation: the latest force innovation's Mahalanobis distance.
    """

    rate_hz: float = 0.0
    latency_s: float = 0.0
    processing_s: float = 0.0
    frames: int = 0
    dropped: int = 0
    rejected_peaks: int = 0
    rejected_forces: int = 0
    force_innovation: float = 0.0


@dataclass
class _PeakTrack:
    kf: KalmanFilter
    born: float
    last_seen: float
    last_real: float = 0.0
    age: int = 1
    missed: int = 0

    @property
    def position(self) -> tuple[float, float]:
        return float(self.kf.x[0, 0]), float(self.kf.x[2, 0])

    def as_track(self) -> Track:
        return Track(
            position=self.position,
            velocity=(float(self.kf.x[1, 0]), float(self.kf.x[3, 0])),
            age=self.age,
            missed=self.missed,
        )


@dataclass
class _Slots:
    """The two fingertip slots; ``confirmed`` once left/right have been told apart."""

    left: _PeakTrack | None = None
    right: _PeakTrack | None = None
    confirmed: bool = False


class PressureFilter:
    """Filters a stream of pressure images into :class:`PressureState` (see the module doc)."""

    def __init__(self, config: FilterConfig | None = None, **overrides: float) -> None:
        base = config or FilterConfig()
        if overrides:
            unknown = set(overrides) - set(FilterConfig.__dataclass_fields__)
            if unknown:
                raise InvalidInputError(
                    f"unknown filter option(s) {sorted(unknown)}; "
                    f"options: {sorted(FilterConfig.__dataclass_fields__)}"
                )
            base = FilterConfig(**{**base.__dict__, **overrides})
        self.config = base
        self.stats = FilterStats()
        self.reset()

    def reset(self) -> None:
        """Forget everything: force estimate, tracks, contact state and statistics."""
        kf = KalmanFilter(dim_x=2, dim_z=1)
        kf.x = np.zeros((2, 1))
        kf.P = np.diag([1.0, 25.0])
        kf.H = np.array([[1.0, 0.0]])
        kf.R = np.array([[self.config.force_std**2]])
        self._force_kf = kf
        self._slots = _Slots()
        self._offset: FloatArray | None = None
        self._t: float | None = None
        self._t_meas: float | None = None
        self._contact = False
        self._cop: tuple[float, float] | None = None
        self._peak_max: tuple[float, float] | None = None
        self._homography: FloatArray | None = None
        self._raw_force = math.nan
        self._meas_std = math.nan
        self._initialised = False
        self._outliers = 0
        self.stats = FilterStats()
        self.state: PressureState | None = None

    def update(self, pimg: PressureImage | None, timestamp: float | None = None) -> PressureState:
        """Advance to ``timestamp`` (default: the image's), fold in ``pimg``; None predicts."""
        t0 = time.perf_counter()
        if timestamp is None:
            if pimg is None:
                raise InvalidInputError("a dropped frame (None) needs an explicit timestamp")
            timestamp = pimg.timestamp
        if not math.isfinite(timestamp):
            raise InvalidInputError(f"timestamp must be finite, got {timestamp}")
        dt = self.config.nominal_dt if self._t is None else timestamp - self._t
        if dt < 0:
            raise InvalidInputError(
                f"timestamps went backwards ({timestamp} after {self._t}); call reset() first"
            )
        self._t = timestamp
        self._predict(dt)
        if pimg is None:
            self.stats.dropped += 1
            self._raw_force = math.nan
            self._coast_tracks(timestamp)
        else:
            self._measure(pimg, timestamp)
        state = self._make_state(timestamp)
        self.stats.processing_s = time.perf_counter() - t0
        self.state = state
        return state

    def _predict(self, dt: float) -> None:
        cfg = self.config
        if dt <= 0:
            return
        F = np.array([[1.0, dt], [0.0, 1.0]])
        Q = Q_discrete_white_noise(2, dt, cfg.force_accel_std**2)
        self._force_kf.predict(F=F, Q=Q)
        Fp = np.kron(np.eye(2), F)
        Qp = Q_discrete_white_noise(2, dt, cfg.peak_accel_std**2, block_size=2)
        for tr in self._tracks():
            tr.kf.predict(F=Fp, Q=Qp)

    def _update_force(self, f: float, std: float | None) -> None:
        """Fold one force measurement in, with the estimator's spread as its noise, unless the
        innovation gate takes it for an outlier."""
        cfg = self.config
        sd = cfg.force_std if std is None else max(cfg.force_std, std)
        self._meas_std = sd
        kf = self._force_kf
        if not self._initialised:
            kf.x = np.array([[f], [0.0]])
            kf.P = np.diag([sd**2, 25.0])
            self._initialised = True
            return
        R = np.array([[sd**2]])
        S = float((kf.H @ kf.P @ kf.H.T)[0, 0] + sd**2)
        d = abs(f - float(kf.x[0, 0])) / math.sqrt(S)
        self.stats.force_innovation = d
        if d > cfg.force_gate:
            self._outliers += 1
            if self._outliers <= cfg.force_gate_frames:
                self.stats.rejected_forces += 1
                return
            kf.x = np.array([[f], [0.0]])
            kf.P = np.diag([sd**2, 25.0])
            self._outliers = 0
            return
        self._outliers = 0
        kf.update(np.array([[f]]), R=R)

    def _measure(self, pimg: PressureImage, timestamp: float) -> None:
        cfg = self.config
        f = pimg.force
        self._update_force(f, pimg.force_std)
        self._raw_force = f
        self._homography = pimg.homography
        if self._t_meas is not None and pimg.timestamp > self._t_meas:
            rate = 1.0 / (pimg.timestamp - self._t_meas)
            old = self.stats.rate_hz
            self.stats.rate_hz = rate if self.stats.frames < 2 else 0.8 * old + 0.2 * rate
        self._t_meas = pimg.timestamp
        self.stats.frames += 1
        self.stats.latency_s = max(0.0, timestamp - pimg.timestamp)

        fx = float(self._force_kf.x[0, 0])
        if self._contact and fx < cfg.contact_off:
            self._contact = False
        elif not self._contact and fx > cfg.contact_on:
            self._contact = True

        peaks = find_peaks(
            pimg.pressure,
            threshold=cfg.peak_threshold,
            min_distance=cfg.peak_min_distance,
            blur=cfg.peak_blur,
            max_peaks=2,
        )
        self._peak_max = (float(peaks[0, 0]), float(peaks[0, 1])) if len(peaks) else None
        self._cop = centre_of_pressure(pimg.pressure, pimg.pixel_area) if self._contact else None
        self._associate(peaks[:, :2], timestamp)

    def _tracks(self) -> list[_PeakTrack]:
        return [t for t in (self._slots.left, self._slots.right) if t is not None]

    def _new_track(self, uv: FloatArray, t: float) -> _PeakTrack:
        cfg = self.config
        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.x = np.array([[uv[0]], [0.0], [uv[1]], [0.0]])
        kf.P = np.diag([cfg.peak_std**2, 100.0**2, cfg.peak_std**2, 100.0**2])
        kf.H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
        kf.R = np.eye(2) * cfg.peak_std**2
        return _PeakTrack(kf=kf, born=t, last_seen=t, last_real=t)

    @staticmethod
    def _mahalanobis(tr: _PeakTrack, z: FloatArray) -> float:
        kf = tr.kf
        y = z.reshape(2, 1) - kf.H @ kf.x
        S = kf.H @ kf.P @ kf.H.T + kf.R
        return float(np.sqrt((y.T @ np.linalg.solve(S, y))[0, 0]))

    def _associate(self, meas: FloatArray, t: float) -> None:
        slots = self._slots
        names = [n for n in ("left", "right") if getattr(slots, n) is not None]
        best: list[tuple[str, int]] = []
        best_cost = math.inf
        idx = list(range(len(meas)))
        for k in range(min(len(names), len(idx)), -1, -1):
            for chosen in itertools.combinations(names, k):
                for perm in itertools.permutations(idx, k):
                    pairs = list(zip(chosen, perm, strict=True))
                    d = [self._mahalanobis(getattr(slots, n), meas[i]) for n, i in pairs]
                    if any(x > self.config.gate for x in d):
                        continue
                    cost = sum(d)
                    if cost < best_cost:
                        best_cost, best = cost, pairs
            if best:
                break
        used = set()
        for n, i in best:
            tr: _PeakTrack = getattr(slots, n)
            tr.kf.update(meas[i].reshape(2, 1))
            tr.last_seen = tr.last_real = t
            tr.age += 1
            tr.missed = 0
            used.add(i)
        seen = {p[0] for p in best}
        for n in names:
            if n not in seen:
                getattr(slots, n).missed += 1
        self._partner(seen, t)
        self._coast_tracks(t)
        fresh = [meas[i] for i in idx if i not in used]
        free = [n for n in ("left", "right") if getattr(slots, n) is None]
        if fresh and len(free) < len(fresh):
            self.stats.rejected_peaks += len(fresh) - len(free)
        self._birth(fresh[: len(free)], t)

    def _partner(self, seen: set[str], t: float) -> None:
        """Keep the tip separation; a tip that vanished while its partner is seen rides along.

        The two fingertips of a gripper keep their spacing, so when one stops pressing (load
        moves to the other tip) its track is carried at the last separation from the partner
        instead of coasting away, and the fingertip mean does not jump by half the spacing.
        """
        s = self._slots
        if s.left is None or s.right is None or not s.confirmed:
            return
        lp, rp = np.array(s.left.position), np.array(s.right.position)
        if seen == {"left", "right"}:
            off = rp - lp
            self._offset = off if self._offset is None else 0.7 * self._offset + 0.3 * off
            return
        if self._offset is None or len(seen) != 1:
            return
        src, dst = (s.left, s.right) if "left" in seen else (s.right, s.left)
        if t - dst.last_real > self.config.partner_timeout:
            return
        sign = 1.0 if "left" in seen else -1.0
        pos = np.array(src.position) + sign * self._offset
        dst.kf.x[0, 0], dst.kf.x[2, 0] = pos
        dst.kf.x[1, 0], dst.kf.x[3, 0] = src.kf.x[1, 0], src.kf.x[3, 0]
        dst.last_seen = t

    def _birth(self, fresh: list[FloatArray], t: float) -> None:
        slots = self._slots
        if not fresh:
            return
        existing = self._tracks()
        if not existing:
            pts = sorted(fresh, key=lambda p: float(p[0]))
            if len(pts) == 2:
                slots.left, slots.right = self._new_track(pts[0], t), self._new_track(pts[1], t)
                slots.confirmed = True
            else:
                slots.left = self._new_track(pts[0], t)
                slots.confirmed = False
            return
        other = existing[0]
        new = self._new_track(fresh[0], t)
        if slots.confirmed:
            if slots.left is None:
                slots.left = new
            else:
                slots.right = new
            return
        if float(fresh[0][0]) < other.position[0]:
            slots.left, slots.right = new, other
        else:
            slots.left, slots.right = other, new
        slots.confirmed = True

    def _coast_tracks(self, t: float) -> None:
        slots = self._slots
        for n in ("left", "right"):
            tr = getattr(slots, n)
            if tr is not None and t - tr.last_seen > self.config.track_timeout:
                setattr(slots, n, None)
        if slots.left is None and slots.right is None:
            slots.confirmed = False
        elif slots.left is None and slots.right is not None and not slots.confirmed:
            slots.left, slots.right = slots.right, None

    def _make_state(self, t: float) -> PressureState:
        x = self._force_kf.x
        return PressureState(
            timestamp=t,
            force=float(x[0, 0]) if self._initialised else 0.0,
            force_rate=float(x[1, 0]) if self._initialised else 0.0,
            raw_force=self._raw_force,
            contact=self._contact,
            cop=self._cop,
            peak_max=self._peak_max if self._contact else None,
            left=self._slots.left.as_track() if self._slots.left else None,
            right=self._slots.right.as_track() if self._slots.right else None,
            frame_age=0.0 if self._t_meas is None else max(0.0, t - self._t_meas),
            homography=self._homography,
            force_std=self._meas_std,
        )
