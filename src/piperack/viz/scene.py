"""What a 3D viewer shows of a run, from the contract's messages: robot, transforms, pipes, force, path.

:class:`ViewerStream` is fed the CDR bytes of the contract topics it reads (``joint_states``,
``rover/odom``, ``probe/wrench``, ``planner/path``) and answers with the viewer's messages, CDR bytes
again (docs/VIEWING.md):

- ``robot_description`` (std_msgs/String, latched): the robot's URDF, the file the plant loads;
- ``tf_static`` (tf2_msgs/TFMessage, latched): the pipe rack, ``world`` -> ``rack_base`` -> one frame
  per pipe on its axis (``support_pipe``, ``inspected_pipe``, as in the rack's URDF);
- ``tf`` (tf2_msgs/TFMessage): every link of the robot's URDF (piperack.viz.frames), once per step,
  when the joint states and the odometry of one stamp are both in (kept by stamp,
  piperack.runtime.pairing: the callbacks of two periods can interleave);
- ``rack/markers`` (visualization_msgs/MarkerArray), once per probe wrench: the two pipes, the planned
  path (once ``planner/path`` is in) and the probe force as an arrow in ``probe_tip``.

Pure: no rclpy; every message is decoded and built by piperack.viz.messages.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from piperack.core.params import PipeParams, RackParams
from piperack.runtime.pairing import StampedInputs
from piperack.viz import messages as mx
from piperack.viz.frames import WORLD_FRAME, RobotFrames, Transform

ROBOT_DESCRIPTION, TF_STATIC, TF, MARKERS = 'robot_description', 'tf_static', 'tf', 'rack/markers'
# Relative topic -> message type of what the stream writes; the first two are latched.
OUTPUTS = {ROBOT_DESCRIPTION: mx.STRING, TF_STATIC: mx.TF, TF: mx.TF, MARKERS: mx.MARKERS}
LATCHED = (ROBOT_DESCRIPTION, TF_STATIC)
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


def rover_pose(odom) -> tuple[float, float, float]:
    """(y, z, roll) of ``rover_body`` in ``world`` from a decoded nav_msgs/Odometry."""
    p, o = odom.pose.pose.position, odom.pose.pose.orientation
    roll = math.atan2(2.0 * (o.w * o.x + o.y * o.z), 1.0 - 2.0 * (o.x * o.x + o.y * o.y))
    return float(p.y), float(p.z), roll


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
    end = FORCE_SCALE_M_PER_N * np.asarray(force, dtype=float)
    return mx.marker(ns, 'probe_tip', 'probe_force', 0, ARROW, scale=(0.008, 0.016, 0.02), rgba=FORCE_RGBA,
                     points=[(0.0, 0.0, 0.0), tuple(end)])


class ViewerStream:
    """The viewer's messages of a run, from its contract messages (module docstring)."""

    def __init__(self, frames: RobotFrames, rack: RackParams) -> None:
        self.frames = frames
        self.rack = rack
        self._state = StampedInputs((JOINT_STATES, ODOM))
        self._emitted = -1
        self._names: tuple[str, ...] = ()
        self._path = np.zeros((0, 3))
        self._force = (0.0, 0.0, 0.0)

    def static(self, ns: int = 0) -> list[Output]:
        """The latched messages: the robot description and the rack's static transforms."""
        return [(ROBOT_DESCRIPTION, mx.string_message(self.frames.urdf_text)),
                (TF_STATIC, mx.tf_message(ns, rack_transforms(self.rack)))]

    def feed(self, topic: str, data: bytes) -> list[Output]:
        """The viewer's messages that the message ``data`` of contract topic ``topic`` completes.

        ValueError when joint states do not match the URDF (piperack.viz.frames.RobotFrames)."""
        if topic not in INPUTS:
            return []
        msg = mx.deserialize(data, INPUTS[topic])
        if topic == JOINT_STATES:
            if tuple(msg.name) != self._names:
                self.frames.check_joint_names(msg.name, f'{topic} (stamp {mx.stamp_ns(msg.header)} ns)')
                self._names = tuple(msg.name)
            self._state.put(JOINT_STATES, mx.stamp_ns(msg.header), msg)
            return self._transforms()
        if topic == ODOM:
            self._state.put(ODOM, mx.stamp_ns(msg.header), rover_pose(msg))
            return self._transforms()
        if topic == WRENCH:
            f = msg.wrench.force
            self._force = (f.x, f.y, f.z)
            return [(MARKERS, self.markers(mx.stamp_ns(msg.header)))]
        self._path = np.array([(p.pose.position.x, p.pose.position.y, p.pose.position.z) for p in msg.poses])
        return [(MARKERS, self.markers(mx.stamp_ns(msg.header)))]

    def transforms(self, joints, pose: tuple[float, float, float]) -> bytes:
        """/tf of decoded joint states ``joints`` with the rover at ``pose`` (y, z, roll)."""
        return mx.tf_message(mx.stamp_ns(joints.header),
                             self.frames.transforms(list(joints.name), joints.position, *pose))

    def _transforms(self) -> list[Output]:
        """/tf of every step now complete, in order (a step re-sent after its /tf: nothing)."""
        out = []
        while (stamp := self._state.due(self._emitted, oldest_first=True)) is not None:
            inputs = self._state.take(stamp)
            self._emitted = stamp
            out.append((TF, self.transforms(inputs[JOINT_STATES], inputs[ODOM])))
        return out

    def markers(self, ns: int) -> bytes:
        """The scene at ``ns``: the pipes, the planned path (if known) and the latest probe force."""
        items = [pipe_marker(ns, frame, k, pipe)
                 for k, (frame, pipe) in enumerate(zip(PIPE_FRAMES, (self.rack.support, self.rack.inspected)))]
        if len(self._path):
            items.append(path_marker(ns, self._path))
        items.append(force_marker(ns, self._force))
        return mx.marker_array(items)
