"""Time law of Section 5: concatenated rectilinear SE(3) segments with a quintic profile (eqs. 4-5).

On a segment from T_i = (p_i, R_i) at t_0 to T_f = (p_f, R_f) at t_0 + T, with tau = (t - t_0) / T:

- arc length (eq. 5): s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, so s, s' and s'' are 0 at both ends
  (velocity and acceleration vanish at every knot and are continuous across knots);
- position: p(t) = p_i + s(tau) (p_f - p_i);
- orientation (axis-angle, Sec. 5): psi = log3(R_i^T R_f) (axis r times angle alpha_f, in the frame of
  R_i), R(t) = R_i exp3(s(tau) psi).  The rotation is about a fixed axis, so the angular velocity in W
  is omega = R_i psi s'(tau) / T and its derivative R_i psi s''(tau) / T^2.  Pinocchio's log3/exp3 are
  exact at zero angle (no division by the angle here).

Twists are [v; w] in W, "local-world-aligned": v = dp/dt of the frame origin, w the angular velocity,
both in W (:class:`~piperack.core.trajectory.TrajectorySample`, frame ``'world'``).  Units m, rad, s.

A hold is a segment whose two poses are equal (zero twist throughout).  Durations are given or derived
from velocity/acceleration limits (:func:`segment_duration`).

For transport (``/planner/ee_trajectory``) the trajectory is published densely at the control rate:
:func:`sample_uniformly` evaluates the analytic law on every control tick, and
:class:`SampledTrajectory` returns those exact samples on the receiving side (zero-order hold between
ticks, never interpolation).  See docs/PLANNER.md.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import pinocchio as pin

from piperack.core.trajectory import TrajectorySample

PEAK_SPEED = 15.0 / 8.0               # max of s'(tau)
PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)  # max of |s''(tau)|


def quintic(tau: float) -> tuple[float, float, float]:
    """s(tau), ds/dtau, d2s/dtau2 of the rest-to-rest quintic on tau in [0, 1] (clamped outside)."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    return (t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2),
            30.0 * t2 * (1.0 - 2.0 * tau + t2),
            60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2))


@dataclass(frozen=True)
class MotionLimits:
    """Limits used to derive segment durations: linear [m/s, m/s^2] and angular [rad/s, rad/s^2]."""

    max_speed: float = 0.2
    max_acceleration: float = 0.5
    max_angular_speed: float = 1.0
    max_angular_acceleration: float = 2.0

    def validate(self) -> None:
        """Raise ValueError naming the first parameter out of its range."""
        for name in ('max_speed', 'max_acceleration', 'max_angular_speed', 'max_angular_acceleration'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'{name}: must be > 0, got {getattr(self, name)}')


def segment_duration(start: pin.SE3, end: pin.SE3, limits: MotionLimits) -> float:
    """Shortest T for which the quintic segment respects ``limits``.

    Peak speed 15/8 L/T and peak acceleration 10/sqrt(3) L/T^2, for the distance L and the angle.
    """
    length = float(np.linalg.norm(end.translation - start.translation))
    angle = float(np.linalg.norm(pin.log3(start.rotation.T @ end.rotation)))
    return max(PEAK_SPEED * length / limits.max_speed,
               math.sqrt(PEAK_ACCELERATION * length / limits.max_acceleration),
               PEAK_SPEED * angle / limits.max_angular_speed,
               math.sqrt(PEAK_ACCELERATION * angle / limits.max_angular_acceleration))


@dataclass(frozen=True)
class Segment:
    """One rectilinear quintic segment from ``start`` at ``t0`` to ``end`` at ``t0 + duration``."""

    t0: float
    duration: float
    start: pin.SE3
    end: pin.SE3

    def __post_init__(self) -> None:
        if not self.duration > 0.0:
            raise ValueError(f'segment at t0={self.t0}: duration must be > 0, got {self.duration}')

    @property
    def displacement(self) -> np.ndarray:
        """p_f - p_i in W [m]."""
        return self.end.translation - self.start.translation

    @property
    def rotation_vector(self) -> np.ndarray:
        """R_i log3(R_i^T R_f): rotation axis times angle, expressed in W [rad]."""
        return self.start.rotation @ pin.log3(self.start.rotation.T @ self.end.rotation)

    def sample(self, t: float) -> TrajectorySample:
        """Pose, twist [v; w] and twist derivative in W at time t (clamped to the segment)."""
        T = self.duration
        s, ds, dds = quintic((t - self.t0) / T)
        psi_local = pin.log3(self.start.rotation.T @ self.end.rotation)
        phi = self.start.rotation @ psi_local
        dp = self.displacement
        if s == 0.0 or s == 1.0:   # the knots themselves, exactly (no log3/exp3 round trip)
            pose = (self.start if s == 0.0 else self.end).copy()
        else:
            pose = pin.SE3(self.start.rotation @ pin.exp3(s * psi_local), self.start.translation + s * dp)
        twist = np.concatenate([dp * ds / T, phi * ds / T])
        acceleration = np.concatenate([dp * dds / T ** 2, phi * dds / T ** 2])
        return TrajectorySample(float(t), pose, twist, acceleration, 'world')


@dataclass(frozen=True)
class PoseTrajectory:
    """Concatenation of quintic segments through knot poses at knot times.

    Sec. 5: "the entire trajectory is obtained as a concatenation of rectilinear paths".  Before the
    first knot and after the last, the pose is held with zero twist.
    """

    times: tuple[float, ...]
    poses: tuple[pin.SE3, ...]

    def __post_init__(self) -> None:
        if len(self.times) != len(self.poses) or len(self.times) < 2:
            raise ValueError(f'need >= 2 knots with one time each, got {len(self.times)} times, '
                             f'{len(self.poses)} poses')
        gaps = np.diff(self.times)
        if np.any(gaps <= 0.0):
            k = int(np.argmax(gaps <= 0.0))
            raise ValueError(f'knot times must increase: t[{k}]={self.times[k]}, t[{k + 1}]={self.times[k + 1]}')

    @classmethod
    def from_durations(cls, poses: Sequence[pin.SE3], durations: Sequence[float], t0: float = 0.0
                       ) -> 'PoseTrajectory':
        """The trajectory through ``poses`` with the given segment durations [s], starting at ``t0``."""
        if len(durations) != len(poses) - 1:
            raise ValueError(f'{len(poses)} poses need {len(poses) - 1} durations, got {len(durations)}')
        times = t0 + np.concatenate([[0.0], np.cumsum(durations)])
        return cls(tuple(float(t) for t in times), tuple(p.copy() for p in poses))

    @property
    def start_time(self) -> float:
        """Time of the first knot [s]."""
        return self.times[0]

    @property
    def end_time(self) -> float:
        """Time of the last knot [s]."""
        return self.times[-1]

    @property
    def duration(self) -> float:
        """Duration [s]."""
        return self.times[-1] - self.times[0]

    def segment(self, k: int) -> Segment:
        """Segment ``k``, from knot k to knot k + 1."""
        return Segment(self.times[k], self.times[k + 1] - self.times[k], self.poses[k], self.poses[k + 1])

    def sample(self, t: float) -> TrajectorySample:
        """T_b,d(t), v_b,d(t) and its derivative in W, evaluated analytically."""
        k = min(max(bisect.bisect_right(self.times, t) - 1, 0), len(self.times) - 2)
        return self.segment(k).sample(t)


# ---- transport: dense samples at the control rate ------------------------------------------------

def sample_uniformly(trajectory: PoseTrajectory, rate_hz: float) -> list[TrajectorySample]:
    """Exact samples at t_start + k / rate_hz, k = 0 .. ceil(duration * rate_hz) (end included)."""
    if rate_hz <= 0.0:
        raise ValueError(f'rate_hz must be > 0, got {rate_hz}')
    n = int(math.ceil(trajectory.duration * rate_hz - 1e-9))
    return [trajectory.sample(trajectory.start_time + k / rate_hz) for k in range(n + 1)]


def samples_to_arrays(samples: Sequence[TrajectorySample]) -> dict[str, np.ndarray]:
    """Flat arrays for a message.

    ``times`` (N,) [s], ``positions`` (N, 3) [m], ``quaternions`` (N, 4) as x, y, z, w (geometry_msgs
    order), ``twists`` and ``accelerations`` (N, 6) [v; w].
    """
    frames = {s.frame for s in samples}
    if len(frames) > 1:
        raise ValueError(f'samples mix frames {sorted(frames)}')
    return {
        'times': np.array([s.t for s in samples]),
        'positions': np.array([s.pose.translation for s in samples]).reshape(-1, 3),
        'quaternions': np.array([pin.Quaternion(s.pose.rotation).coeffs() for s in samples]).reshape(-1, 4),
        'twists': np.array([s.twist for s in samples]).reshape(-1, 6),
        'accelerations': np.array([s.acceleration for s in samples]).reshape(-1, 6),
    }


def samples_from_arrays(arrays: Mapping[str, np.ndarray], frame: str = 'world') -> list[TrajectorySample]:
    """Inverse of :func:`samples_to_arrays` (quaternions are renormalised)."""
    times = np.asarray(arrays['times'], dtype=float)
    out = []
    for k, t in enumerate(times):
        x, y, z, w = np.asarray(arrays['quaternions'][k], dtype=float)
        quat = pin.Quaternion(w, x, y, z)
        quat.normalize()
        pose = pin.SE3(quat.matrix(), np.asarray(arrays['positions'][k], dtype=float))
        out.append(TrajectorySample(float(t), pose, np.asarray(arrays['twists'][k], dtype=float).copy(),
                                    np.asarray(arrays['accelerations'][k], dtype=float).copy(), frame))
    return out


@dataclass(frozen=True)
class SampledTrajectory:
    """Receiver side of the dense transport: the exact samples of the control ticks.

    ``sample(t)`` returns the sample of the latest tick at or before t (1 us tolerance, so sim-time
    stamps with nanosecond rounding hit their own tick): exact on the control grid, a zero-order hold
    in between, the first sample before the start and the last (a rest pose) after the end.
    """

    samples: tuple[TrajectorySample, ...]

    def __post_init__(self) -> None:
        if len(self.samples) < 2:
            raise ValueError(f'need >= 2 samples, got {len(self.samples)}')
        gaps = np.diff([s.t for s in self.samples])
        if np.any(gaps <= 0.0) or np.ptp(gaps) > 1e-6:
            raise ValueError(f'samples must be uniformly spaced in time (gaps {gaps.min():.9f} .. '
                             f'{gaps.max():.9f} s)')

    @property
    def period(self) -> float:
        """Sampling period [s]."""
        return (self.samples[-1].t - self.samples[0].t) / (len(self.samples) - 1)

    @property
    def start_time(self) -> float:
        """Time of the first sample [s]."""
        return self.samples[0].t

    @property
    def duration(self) -> float:
        """Duration [s]."""
        return self.samples[-1].t - self.samples[0].t

    def sample(self, t: float) -> TrajectorySample:
        """The sample of the tick at or before ``t`` (the first or last outside the span)."""
        k = int(math.floor((t - self.start_time) / self.period + 1e-6 / self.period))
        return self.samples[min(max(k, 0), len(self.samples) - 1)]
