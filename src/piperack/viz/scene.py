"""What a 3D viewer shows of a run, from the contract's messages: robot, transforms, pipes, force, path.

:class:`ViewerStream` is fed the CDR bytes of the contract topics it reads (``joint_states``,
``rover/odom``, ``probe/wrench``, ``planner/path``) and answers with the viewer's messages, CDR bytes
again (docs/VIEWING.md):

- ``robot_description`` (std_msgs/String, latched): the robot's URDF, the file the plant loads;
- ``tf_static`` (tf2_msgs/TFMessage, latched): the pipe rack, ``world`` -> ``rack_base`` -> one frame
  per pipe on its axis (``support_pipe``, ``inspected_pipe``, as in the rack's URDF);
- ``rack/markers`` (visualization_msgs/MarkerArray, latched): the two pipes, and the planned path once
  ``planner/path`` is in; written at the start and again whenever the path comes (a viewer keeps a
  marker of lifetime 0 until a marker of the same namespace and id replaces it, and a viewer opening
  the bag at any time gets the topic's newest message);
- ``tf`` (tf2_msgs/TFMessage): every link of the robot's URDF (piperack.viz.frames), once per step,
  when the joint states and the odometry of one stamp are both in (kept by stamp,
  piperack.runtime.pairing: the callbacks of two periods can interleave);
- ``rack/probe_force`` (visualization_msgs/Marker), once per probe wrench: the force the pipe exerts
  on the probe, an arrow in ``probe_tip``.

Pure: no rclpy; every message is decoded and built by piperack.viz.messages (per step by its fast
paths: the same bytes as rosbags').
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from piperack.core.params import PipeParams, RackParams
from piperack.runtime.pairing import StampedInputs
from piperack.viz import messages as mx
from piperack.viz.frames import WORLD_FRAME, RobotFrames, Transform

ROBOT_DESCRIPTION, TF_STATIC, MARKERS = 'robot_description', 'tf_static', 'rack/markers'
TF, FORCE = 'tf', 'rack/probe_force'
# Relative topic -> message type of what the stream writes; the first three are latched.
OUTPUTS = {ROBOT_DESCRIPTION: mx.STRING, TF_STATIC: mx.TF, MARKERS: mx.MARKERS, TF: mx.TF, FORCE: mx.MARKER}
LATCHED = (ROBOT_DESCRIPTION, TF_STATIC, MARKERS)
JOINT_STATES, ODOM, WRENCH, PATH = 'joint_states', 'rover/odom', 'probe/wrench', 'planner/path'
# Relative topic -> message type of what the stream reads.
INPUTS = {JOINT_STATES: 'sensor_msgs/msg/JointState', ODOM: 'nav_msgs/msg/Odometry',
          WRENCH: 'geometry_msgs/msg/WrenchStamped', PATH: 'nav_msgs/msg/Path'}
RACK_FRAME = 'rack_base'
PIPE_FRAMES = ('support_pipe', 'inspected_pipe')
# The probe force drawn 2 cm per newton: the 9 N plateau is an 18 cm arrow beside a 27 cm pipe.
FORCE_SCALE_M_PER_N = 0.02
PIPE_RGBA = (0.6, 0.6, 0.65, 0.6)
PATH_RGBA = (0.2, 0.8, 0.2, 1.0)
FORCE_RGBA = (0.9, 0.1, 0.1, 1.0)
# visualization_msgs/Marker types
ARROW, CYLINDER, LINE_STRIP = 0, 3, 4
# A quarter turn about y: a marker cylinder's axis (its z) along the pipes' axis (x).
ALONG_X = (0.0, math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4))

Output = tuple[str, bytes]


def rover_pose(pose: Sequence[float]) -> tuple[float, float, float]:
    """(y, z, roll) of ``rover_body`` in ``world`` from the odometry's pose (x, y, z, qx, qy, qz, qw)."""
    _, y, z, qx, qy, qz, qw = pose
    roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    return float(y), float(z), roll


def rack_transforms(rack: RackParams) -> list[Transform]:
    """The static tree of the pipe rack: ``world`` -> ``rack_base`` -> each pipe's axis frame."""
    out = [Transform(WORLD_FRAME, RACK_FRAME, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))]
    for frame, pipe in zip(PIPE_FRAMES, (rack.support, rack.inspected)):
        out.append(Transform(RACK_FRAME, frame, (0.0, *pipe.center), (0.0, 0.0, 0.0, 1.0)))
    return out


def pipe_marker(ns: int, frame: str, ident: int, pipe: PipeParams):
    return mx.marker(ns, frame, 'pipes', ident, CYLINDER, rotation=ALONG_X,
                     scale=(2 * pipe.radius, 2 * pipe.radius, pipe.length), rgba=PIPE_RGBA)


def path_marker(ns: int, points: np.ndarray):
    return mx.marker(ns, WORLD_FRAME, 'planned_path', 0, LINE_STRIP, scale=(0.005, 0.0, 0.0), rgba=PATH_RGBA,
                     points=[tuple(p) for p in points])


def force_marker(ns: int, force: Sequence[float]):
    """The force the pipe exerts on the probe, an arrow from the tip (``probe_tip`` frame)."""
    return _arrow(ns, tuple(FORCE_SCALE_M_PER_N * np.asarray(force, dtype=float)))


def _arrow(ns: int, end: tuple[float, ...]):
    return mx.marker(ns, 'probe_tip', 'probe_force', 0, ARROW, scale=(0.008, 0.016, 0.02), rgba=FORCE_RGBA,
                     points=[(0.0, 0.0, 0.0), end])


class ForceArrow:
    """The bytes of :func:`force_marker` per wrench, from a template (piperack.viz.messages.CdrTemplate)."""

    def __init__(self) -> None:
        data = mx.serialize(_arrow(mx.SENTINEL_STAMP_NS, tuple(mx.sentinels(3))))
        self._template = mx.CdrTemplate(data, 3, 1)

    def encode(self, ns: int, force: Sequence[float]) -> bytes:
        return self._template.fill(ns, FORCE_SCALE_M_PER_N * np.asarray(force, dtype=float))


class ViewerStream:
    """The viewer's messages of a run, from its contract messages (module docstring)."""

    def __init__(self, frames: RobotFrames, rack: RackParams) -> None:
        self.frames = frames
        self.rack = rack
        self._state = StampedInputs((JOINT_STATES, ODOM))
        self._emitted = -1
        self._names: tuple[str, ...] = ()
        self._path = np.zeros((0, 3))
        self._read_joints = mx.JointStateReader()
        self._tf = mx.TfEncoder(frames.pairs)
        self._arrow = ForceArrow()
        self._scene = self.markers(0)
        self._static = [(ROBOT_DESCRIPTION, mx.string_message(self.frames.urdf_text)),
                        (TF_STATIC, mx.tf_message(0, rack_transforms(self.rack)))]

    def static(self) -> list[Output]:
        """The latched messages (stamp 0): the robot description, the rack's static transforms and the
        scene's markers as they are now (the pipes, and the planned path once it is in)."""
        return [*self._static, (MARKERS, self._scene)]

    def feed(self, topic: str, data: bytes) -> list[Output]:
        """The viewer's messages that the message ``data`` of contract topic ``topic`` completes.

        ValueError when joint states do not match the URDF (piperack.viz.frames.RobotFrames)."""
        if topic == JOINT_STATES:
            stamp, names, positions = self._read_joints(data)
            if names != self._names:
                self.frames.check_joint_names(names, f'{topic} (stamp {stamp} ns)')
                self._names = names
            self._state.put(JOINT_STATES, stamp, (names, positions))
            return self._transforms()
        if topic == ODOM:
            stamp, pose = mx.odometry_pose(data)
            self._state.put(ODOM, stamp, rover_pose(pose))
            return self._transforms()
        if topic == WRENCH:
            stamp, force = mx.wrench_force(data)
            return [(FORCE, self._arrow.encode(stamp, force))]
        if topic == PATH:
            msg = mx.deserialize(data, INPUTS[PATH])
            self._path = np.array([(p.pose.position.x, p.pose.position.y, p.pose.position.z) for p in msg.poses])
            self._scene = self.markers(mx.stamp_ns(msg.header))
            return [(MARKERS, self._scene)]
        return []

    def transforms(self, stamp_ns: int, names: Sequence[str], positions: Sequence[float],
                   pose: tuple[float, float, float]) -> bytes:
        """/tf at ``stamp_ns`` of joint positions by name with the rover at ``pose`` (y, z, roll)."""
        return self._tf.encode(stamp_ns, self.frames.poses(names, positions, *pose))

    def _transforms(self) -> list[Output]:
        """/tf of every step now complete, in order (a step re-sent after its /tf: nothing)."""
        out = []
        while (stamp := self._state.due(self._emitted, oldest_first=True)) is not None:
            inputs = self._state.take(stamp)
            self._emitted = stamp
            out.append((TF, self.transforms(stamp, *inputs[JOINT_STATES], inputs[ODOM])))
        return out

    def markers(self, ns: int) -> bytes:
        """The scene at ``ns``: the pipes and the planned path (if known)."""
        items = [pipe_marker(ns, frame, k, pipe)
                 for k, (frame, pipe) in enumerate(zip(PIPE_FRAMES, (self.rack.support, self.rack.inspected)))]
        if len(self._path):
            items.append(path_marker(ns, self._path))
        return mx.marker_array(items)
