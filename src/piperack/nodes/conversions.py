"""Message <-> core conversions of the ROS interface (docs/INTERFACES.md), pure: no rclpy graph.

Every ``parse_*`` function validates what it reads and raises :class:`Rejected` with a human reason
(wrong joint names, wrong lengths, NaN/inf, wrong frame) so a node can report it on /diagnostics and
never apply it.  Every ``*_msg`` function builds a standard common_interfaces message.

Conventions: stamps travel as integer nanoseconds of sim time (``stamp_ns``) so the lockstep
protocol can match "the command for step k" exactly; wrenches and twists are [linear; angular]
(Pinocchio order); the rover moves in the sagittal plane y-z of W and rolls about +x.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import pinocchio as pin
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Transform, Twist, WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from piperack import labels
from piperack.core.geometry import roll_from_quaternion
from piperack.core.trajectory import TrajectorySample

WORLD_FRAME = 'world'
ROVER_FRAME = 'rover_body'
PROBE_FRAME = 'probe_tip'
EQUIVALENT_WHEELS = ('wheel_1', 'wheel_2')
TRAJECTORY_JOINT = 'probe_tip'
# TrajectorySample.frame <-> header.frame_id of the trajectory message.
_SAMPLE_FRAMES = {'world': WORLD_FRAME, 'rover': ROVER_FRAME}

NS_PER_S = 1_000_000_000


class Rejected(ValueError):
    """A message that must not be applied; ``str(exc)`` is the reason reported on /diagnostics."""


# ---------------------------------------------------------------- time

def seconds_to_ns(t: float) -> int:
    return int(round(t * NS_PER_S))


def ns_to_seconds(ns: int) -> float:
    return ns / NS_PER_S


def stamp_msg(ns: int) -> Time:
    return Time(sec=int(ns // NS_PER_S), nanosec=int(ns % NS_PER_S))


def stamp_ns(stamp: Time) -> int:
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def clock_msg(ns: int) -> Clock:
    return Clock(clock=stamp_msg(ns))


def _finite(values: np.ndarray, what: str) -> np.ndarray:
    if not np.all(np.isfinite(values)):
        bad = [i for i, v in enumerate(values.reshape(-1)) if not math.isfinite(v)]
        raise Rejected(f'{what}: non-finite value at index {bad[0]}')
    return values


# ---------------------------------------------------------------- JointState

@dataclass(frozen=True)
class JointVector:
    """A validated JointState, reordered to the expected joint order (empty arrays if absent)."""

    stamp_ns: int
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


def joint_state_msg(ns: int, names: Sequence[str], position: Sequence[float] = (),
                    velocity: Sequence[float] = (), effort: Sequence[float] = ()) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp_msg(ns)
    msg.name = list(names)
    msg.position = [float(v) for v in position]
    msg.velocity = [float(v) for v in velocity]
    msg.effort = [float(v) for v in effort]
    return msg


def parse_joint_state(msg: JointState, expected: Sequence[str],
                      require: Sequence[str] = ('position', 'velocity')) -> JointVector:
    """Validate ``msg`` against the ``expected`` joint names (any order) and reorder to it.

    Each field listed in ``require`` must have one finite value per joint; the others may be empty
    or complete (never partial, never non-finite).
    """
    names = list(msg.name)
    expected = tuple(expected)
    if len(set(names)) != len(names):
        raise Rejected(f'duplicate joint names in {names}')
    if set(names) != set(expected):
        missing = sorted(set(expected) - set(names))
        unknown = sorted(set(names) - set(expected))
        raise Rejected(f'joint names do not match: missing {missing}, unknown {unknown}')
    order = [names.index(n) for n in expected]
    out = {}
    for field in ('position', 'velocity', 'effort'):
        values = np.asarray(getattr(msg, field), dtype=float)
        if values.size == 0 and field not in require:
            out[field] = values
            continue
        if values.size != len(names):
            raise Rejected(f'{field}: {values.size} values for {len(names)} joints')
        out[field] = _finite(values[order], field)
    return JointVector(stamp_ns(msg.header.stamp), expected, out['position'], out['velocity'], out['effort'])


# ---------------------------------------------------------------- Odometry

@dataclass(frozen=True)
class RoverState:
    """Pose and twist of S in W, sagittal: position (y, z) [m], roll about +x [rad] and their rates."""

    stamp_ns: int
    y: float
    z: float
    roll: float
    y_dot: float
    z_dot: float
    roll_dot: float

    @property
    def origin(self) -> np.ndarray:
        return np.array([self.y, self.z])

    @property
    def origin_rate(self) -> np.ndarray:
        return np.array([self.y_dot, self.z_dot])


def odometry_msg(state: RoverState, x: float = 0.0) -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp_msg(state.stamp_ns)
    msg.header.frame_id = WORLD_FRAME
    msg.child_frame_id = ROVER_FRAME
    pose = msg.pose.pose
    pose.position.x, pose.position.y, pose.position.z = float(x), float(state.y), float(state.z)
    pose.orientation.x = math.sin(0.5 * state.roll)
    pose.orientation.w = math.cos(0.5 * state.roll)
    msg.twist.twist.linear.y = float(state.y_dot)
    msg.twist.twist.linear.z = float(state.z_dot)
    msg.twist.twist.angular.x = float(state.roll_dot)
    return msg


def parse_odometry(msg: Odometry) -> RoverState:
    if msg.header.frame_id != WORLD_FRAME or msg.child_frame_id != ROVER_FRAME:
        raise Rejected(f'odometry frames {msg.header.frame_id!r} -> {msg.child_frame_id!r}, '
                       f'expected {WORLD_FRAME!r} -> {ROVER_FRAME!r}')
    p, o, v, w = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear, \
        msg.twist.twist.angular
    values = np.array([p.y, p.z, o.x, o.y, o.z, o.w, v.y, v.z, w.x], dtype=float)
    _finite(values, 'odometry')
    norm = math.sqrt(o.x ** 2 + o.y ** 2 + o.z ** 2 + o.w ** 2)
    if abs(norm - 1.0) > 1e-3:
        raise Rejected(f'odometry orientation is not a unit quaternion (norm {norm:.4g})')
    roll = roll_from_quaternion(o.x, o.y, o.z, o.w)
    return RoverState(stamp_ns(msg.header.stamp), float(p.y), float(p.z), roll, float(v.y), float(v.z),
                      float(w.x))


# ---------------------------------------------------------------- WrenchStamped

def wrench_msg(ns: int, frame: str, wrench: Sequence[float]) -> WrenchStamped:
    """``wrench`` = [force; torque] (6,) [N, N m]."""
    msg = WrenchStamped()
    msg.header.stamp = stamp_msg(ns)
    msg.header.frame_id = frame
    f, t = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, t.x, t.y, t.z = (float(v) for v in wrench)
    return msg


def parse_wrench(msg: WrenchStamped, frame: str) -> np.ndarray:
    """[force; torque] (6,) from ``msg``, which must be expressed in ``frame``."""
    if msg.header.frame_id != frame:
        raise Rejected(f'wrench in frame {msg.header.frame_id!r}, expected {frame!r}')
    f, t = msg.wrench.force, msg.wrench.torque
    return _finite(np.array([f.x, f.y, f.z, t.x, t.y, t.z], dtype=float), 'wrench')


# ---------------------------------------------------------------- trajectory

def trajectory_msg(samples: Sequence[TrajectorySample], ns: int) -> MultiDOFJointTrajectory:
    """The planned E-E motion as one MultiDOFJointTrajectory (joint ``probe_tip``), times from 0."""
    if not samples:
        raise ValueError('a trajectory needs at least one sample')
    frames = {s.frame for s in samples}
    if len(frames) != 1 or next(iter(frames)) not in _SAMPLE_FRAMES:
        raise ValueError(f'samples must share one frame of {sorted(_SAMPLE_FRAMES)}, got {sorted(frames)}')
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = stamp_msg(ns)
    msg.header.frame_id = _SAMPLE_FRAMES[samples[0].frame]
    msg.joint_names = [TRAJECTORY_JOINT]
    for s in samples:
        point = MultiDOFJointTrajectoryPoint()
        tf = Transform()
        tf.translation.x, tf.translation.y, tf.translation.z = (float(v) for v in s.pose.translation)
        qx, qy, qz, qw = pin.Quaternion(s.pose.rotation).coeffs()
        tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w = float(qx), float(qy), float(qz), float(qw)
        point.transforms = [tf]
        point.velocities = [_twist(s.twist)]
        point.accelerations = [_twist(s.acceleration)]
        t_ns = seconds_to_ns(s.t)
        point.time_from_start = Duration(sec=int(t_ns // NS_PER_S), nanosec=int(t_ns % NS_PER_S))
        msg.points.append(point)
    return msg


def _twist(v: np.ndarray) -> Twist:
    tw = Twist()
    tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.x, tw.angular.y, tw.angular.z = (float(x) for x in v)
    return tw


def _vec6(tw: Twist) -> list[float]:
    return [tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.x, tw.angular.y, tw.angular.z]


@dataclass(frozen=True)
class DecodedTrajectory:
    """A decoded trajectory message: samples at times ``t`` (strictly increasing) [s], interpolated
    between them (the control-grid transport with exact samples is core.time_law.SampledTrajectory).

    :meth:`sample` interpolates between samples (linearly for position, twist and acceleration, along
    the geodesic for the rotation) and holds the first/last sample outside the sampled span.
    """

    frame: str
    t: np.ndarray             # (N,)
    position: np.ndarray      # (N, 3)
    rotation: np.ndarray      # (N, 3, 3)
    twist: np.ndarray         # (N, 6)
    acceleration: np.ndarray  # (N, 6)

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def sample(self, t: float) -> TrajectorySample:
        if t <= self.t[0] or len(self.t) == 1:
            return self._at(0, t)
        if t >= self.t[-1]:
            return self._at(len(self.t) - 1, t)
        i = int(np.searchsorted(self.t, t, side='right')) - 1
        a = (t - self.t[i]) / (self.t[i + 1] - self.t[i])
        R0, R1 = self.rotation[i], self.rotation[i + 1]
        R = R0 @ pin.exp3(a * pin.log3(R0.T @ R1))
        lerp = lambda arr: (1.0 - a) * arr[i] + a * arr[i + 1]  # noqa: E731
        return TrajectorySample(t, pin.SE3(R, lerp(self.position)), lerp(self.twist), lerp(self.acceleration),
                                self.frame)

    def _at(self, i: int, t: float) -> TrajectorySample:
        held = 0 < t < self.t[0] or t > self.t[-1]
        zero = np.zeros(6)
        return TrajectorySample(t, pin.SE3(self.rotation[i].copy(), self.position[i].copy()),
                                zero if held else self.twist[i].copy(), zero if held else self.acceleration[i].copy(),
                                self.frame)


def parse_trajectory(msg: MultiDOFJointTrajectory) -> DecodedTrajectory:
    frames = {v: k for k, v in _SAMPLE_FRAMES.items()}
    if msg.header.frame_id not in frames:
        raise Rejected(f'trajectory frame {msg.header.frame_id!r}, expected one of {sorted(frames)}')
    if list(msg.joint_names) != [TRAJECTORY_JOINT]:
        raise Rejected(f'trajectory joints {list(msg.joint_names)}, expected [{TRAJECTORY_JOINT!r}]')
    if not msg.points:
        raise Rejected('trajectory has no points')
    n = len(msg.points)
    t = np.empty(n)
    pos, rot = np.empty((n, 3)), np.empty((n, 3, 3))
    vel, acc = np.empty((n, 6)), np.empty((n, 6))
    for k, point in enumerate(msg.points):
        if len(point.transforms) != 1 or len(point.velocities) != 1 or len(point.accelerations) != 1:
            raise Rejected(f'trajectory point {k}: expected one transform, velocity and acceleration')
        tr, q = point.transforms[0].translation, point.transforms[0].rotation
        quat = np.array([q.x, q.y, q.z, q.w], dtype=float)
        _finite(quat, f'trajectory point {k} rotation')
        norm = float(np.linalg.norm(quat))
        if abs(norm - 1.0) > 1e-3:
            raise Rejected(f'trajectory point {k}: rotation is not a unit quaternion (norm {norm:.4g})')
        t[k] = point.time_from_start.sec + point.time_from_start.nanosec / NS_PER_S
        pos[k] = _finite(np.array([tr.x, tr.y, tr.z], dtype=float), f'trajectory point {k} translation')
        rot[k] = pin.Quaternion(quat[3], *quat[:3]).normalized().toRotationMatrix()
        vel[k] = _finite(np.array(_vec6(point.velocities[0])), f'trajectory point {k} velocity')
        acc[k] = _finite(np.array(_vec6(point.accelerations[0])), f'trajectory point {k} acceleration')
    if n > 1 and np.any(np.diff(t) <= 0.0):
        raise Rejected('trajectory times are not strictly increasing')
    return DecodedTrajectory(frames[msg.header.frame_id], t, pos, rot, vel, acc)


# ---------------------------------------------------------------- labelled arrays, diagnostics

def labelled_msg(fields: Mapping[str, float]) -> Float64MultiArray:
    msg = Float64MultiArray()
    labels.fill_multiarray(msg, fields, MultiArrayDimension)
    return msg


def parse_labelled(msg: Float64MultiArray) -> dict[str, float]:
    if len(msg.layout.dim) != 1:
        raise Rejected(f'labelled array must have one dimension, got {len(msg.layout.dim)}')
    try:
        return labels.as_mapping(msg.layout.dim[0].label, msg.data)
    except ValueError as exc:
        raise Rejected(str(exc)) from exc


LEVELS = {'OK': DiagnosticStatus.OK, 'WARN': DiagnosticStatus.WARN, 'ERROR': DiagnosticStatus.ERROR,
          'STALE': DiagnosticStatus.STALE}
LEVEL_NAMES = {v: k for k, v in LEVELS.items()}


def diagnostic_status(name: str, hardware_id: str, level: str, message: str,
                      values: Mapping[str, object]) -> DiagnosticStatus:
    if level not in LEVELS:
        raise ValueError(f'diagnostic level {level!r}, expected one of {sorted(LEVELS)}')
    return DiagnosticStatus(level=LEVELS[level], name=name, message=message, hardware_id=hardware_id,
                            values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()])

