"""The viewer's ROS 2 messages as CDR bytes, through rosbags' Jazzy typestore (no rclpy).

rclpy has no tf2_msgs among the Jazzy wheels, so every message of the viewer (tf2_msgs/TFMessage,
visualization_msgs/MarkerArray, std_msgs/String) is built and serialised here, and the contract
messages it reads (joint states, odometry, wrench, path) are decoded here: the recorder, ``piperack bag
augment`` and the Foxglove node share these bytes.  :func:`schema` gives the ``ros2msg`` definition
text a Foxglove channel or an MCAP schema carries.

Per control step, fast paths that give the same bytes (tests/viz/test_messages.py):

- reading: :class:`JointStateReader`, :func:`odometry_pose` and :func:`wrench_force` take the few
  fields a viewer needs straight from the CDR bytes (``struct``, plain CDR of either byte order; names
  decoded again only when they change), instead of building every field's object;
- writing: :class:`CdrTemplate` is a message serialised once by rosbags with marker values where the
  numbers of a step go; a step writes its stamp and numbers at those offsets (:class:`TfEncoder`:
  a TFMessage of fixed frames, ``force_arrow``: the probe-force Marker).
"""
from __future__ import annotations

import struct
from typing import Any, Sequence

import numpy as np
from rosbags.typesys import Stores, get_typestore

from piperack.viz.frames import Transform

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
T = TYPESTORE.types
TF = 'tf2_msgs/msg/TFMessage'
MARKERS = 'visualization_msgs/msg/MarkerArray'
MARKER = 'visualization_msgs/msg/Marker'
STRING = 'std_msgs/msg/String'


def serialize(msg: Any) -> bytes:
    return bytes(TYPESTORE.serialize_cdr(msg, msg.__msgtype__))


def deserialize(data: bytes, msgtype: str) -> Any:
    return TYPESTORE.deserialize_cdr(data, msgtype)


def schema(msgtype: str) -> str:
    """The ``ros2msg`` definition of ``msgtype`` with its dependencies (MCAP's and Foxglove's form)."""
    return TYPESTORE.generate_msgdef(msgtype, ros_version=2)[0]


def stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _time(ns: int):
    return T['builtin_interfaces/msg/Time'](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def header(ns: int, frame: str):
    return T['std_msgs/msg/Header'](stamp=_time(ns), frame_id=frame)


def point(x: float, y: float, z: float):
    return T['geometry_msgs/msg/Point'](x=float(x), y=float(y), z=float(z))


def quaternion(x: float, y: float, z: float, w: float):
    return T['geometry_msgs/msg/Quaternion'](x=float(x), y=float(y), z=float(z), w=float(w))


def tf_message(ns: int, transforms: Sequence[Transform]) -> bytes:
    """tf2_msgs/TFMessage of ``transforms``, every one stamped ``ns``."""
    vec, tr, ts = T['geometry_msgs/msg/Vector3'], T['geometry_msgs/msg/Transform'], \
        T['geometry_msgs/msg/TransformStamped']
    return serialize(T[TF](transforms=[
        ts(header=header(ns, t.parent), child_frame_id=t.child,
           transform=tr(translation=vec(x=t.translation[0], y=t.translation[1], z=t.translation[2]),
                        rotation=quaternion(*t.rotation)))
        for t in transforms]))


def string_message(text: str) -> bytes:
    return serialize(T[STRING](data=text))


def marker(ns: int, frame: str, name: str, ident: int, kind: int, *, position=(0.0, 0.0, 0.0),
           rotation=(0.0, 0.0, 0.0, 1.0), scale=(1.0, 1.0, 1.0), rgba=(1.0, 1.0, 1.0, 1.0),
           points: Sequence[Sequence[float]] = ()):
    """A visualization_msgs/Marker (ADD) with the fields a scene needs; the rest empty."""
    m = T['visualization_msgs/msg/Marker']
    return m(header=header(ns, frame), ns=name, id=ident, type=kind, action=m.ADD,
             pose=T['geometry_msgs/msg/Pose'](position=point(*position), orientation=quaternion(*rotation)),
             scale=T['geometry_msgs/msg/Vector3'](x=float(scale[0]), y=float(scale[1]), z=float(scale[2])),
             color=T['std_msgs/msg/ColorRGBA'](r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]),
                                               a=float(rgba[3])),
             lifetime=T['builtin_interfaces/msg/Duration'](sec=0, nanosec=0), frame_locked=True,
             points=[point(*p) for p in points], colors=[], texture_resource='',
             texture=T['sensor_msgs/msg/CompressedImage'](header=header(0, ''), format='', data=_empty()),
             uv_coordinates=[], text='', mesh_resource='', mesh_file=T['visualization_msgs/msg/MeshFile'](
                 filename='', data=_empty()), mesh_use_embedded_materials=False)


def _empty() -> np.ndarray:
    return np.zeros(0, dtype=np.uint8)


def marker_array(markers: Sequence[Any]) -> bytes:
    return serialize(T[MARKERS](markers=list(markers)))


# -- reading the contract's messages: the viewer's fields straight from the CDR bytes -------------------
# rmw encapsulation (the first two bytes): plain CDR, big or little endian.
_BYTE_ORDER = {b'\x00\x00': '>', b'\x00\x01': '<'}


def _order(data: bytes) -> str:
    try:
        return _BYTE_ORDER[bytes(data[:2])]
    except KeyError:
        raise ValueError(f'not plain CDR (encapsulation {bytes(data[:4]).hex()})') from None


def _align(offset: int, size: int) -> int:
    """``offset`` rounded up to a multiple of ``size`` counted from the end of the 4-byte encapsulation."""
    return offset + (-(offset - 4)) % size


def _header(data: bytes, e: str) -> tuple[int, int]:
    """(stamp [ns], offset after the std_msgs/Header) of a message that starts with one."""
    sec, nanosec, length = struct.unpack_from(e + 'iII', data, 4)
    return sec * 1_000_000_000 + nanosec, 16 + length


def _skip_string(data: bytes, offset: int, e: str) -> int:
    offset = _align(offset, 4)
    return offset + 4 + struct.unpack_from(e + 'I', data, offset)[0]


class JointStateReader:
    """sensor_msgs/JointState -> (stamp [ns], names, positions); the names are decoded again only when
    their bytes change (they do not, message after message)."""

    def __init__(self) -> None:
        self._names_bytes = b''
        self._names: tuple[str, ...] = ()

    def __call__(self, data: bytes) -> tuple[int, tuple[str, ...], np.ndarray]:
        e = _order(data)
        stamp, p = _header(data, e)
        start = _align(p, 4)
        if data[start:start + len(self._names_bytes)] == self._names_bytes and self._names_bytes:
            names, p = self._names, start + len(self._names_bytes)
        else:
            count, p = struct.unpack_from(e + 'I', data, start)[0], start + 4
            out = []
            for _ in range(count):
                p = _align(p, 4)
                length = struct.unpack_from(e + 'I', data, p)[0]
                out.append(bytes(data[p + 4:p + 3 + length]).decode())
                p += 4 + length
            names = tuple(out)
            self._names_bytes, self._names = bytes(data[start:p]), names
        p = _align(p, 4)
        count = struct.unpack_from(e + 'I', data, p)[0]
        p = _align(p + 4, 8) if count else p + 4
        return stamp, names, np.frombuffer(data, dtype=e + 'f8', count=count, offset=p)


def odometry_pose(data: bytes) -> tuple[int, tuple[float, ...]]:
    """nav_msgs/Odometry -> (stamp [ns], (x, y, z, qx, qy, qz, qw) of its pose)."""
    e = _order(data)
    stamp, p = _header(data, e)
    return stamp, struct.unpack_from(e + '7d', data, _align(_skip_string(data, p, e), 8))


def wrench_force(data: bytes) -> tuple[int, tuple[float, float, float]]:
    """geometry_msgs/WrenchStamped -> (stamp [ns], its force)."""
    e = _order(data)
    stamp, p = _header(data, e)
    fx, fy, fz = struct.unpack_from(e + '3d', data, _align(p, 8))
    return stamp, (fx, fy, fz)


# -- writing: a message serialised once, its numbers written per step -----------------------------------
# Marker values put where a step's numbers go (found in the bytes, each exactly once) and the marker stamp.
_SENTINEL_BASE = -8.123456789012345e-297
SENTINEL_STAMP_NS = 2_000_000_001 * 1_000_000_000 + 987_654_321


def sentinels(count: int) -> np.ndarray:
    """``count`` distinct doubles to build a template with (their bytes occur nowhere else)."""
    return _SENTINEL_BASE * (1.0 + np.arange(count) / 1024.0)


class CdrTemplate:
    """The CDR bytes of one message shape: ``data`` (little endian, built with ``sentinels(n)`` for the
    n numbers of a step and SENTINEL_STAMP_NS for every stamp of a step), filled per step."""

    def __init__(self, data: bytes, numbers: int, stamps: int) -> None:
        if _order(data) != '<':
            raise ValueError('a template is little-endian CDR')
        self.size = len(data)
        words = -(-(self.size - 4) // 8)
        # 4 bytes before the message: its body (after the encapsulation) starts 8-aligned in memory.
        self._buf = np.zeros(8 + 8 * words, dtype=np.uint8)
        self._buf[4:4 + self.size] = np.frombuffer(data, dtype=np.uint8)
        self._f64 = self._buf[8:].view('<f8')
        self._i32, self._u32 = self._buf.view('<i4'), self._buf.view('<u4')
        self._numbers = np.array([self._find_once(data, struct.pack('<d', v), 8) for v in sentinels(numbers)],
                                 dtype=np.intp) - 4
        self._numbers //= 8
        stamp = struct.pack('<iI', *divmod(SENTINEL_STAMP_NS, 1_000_000_000))
        at = [i for i in range(4, self.size - 7, 4) if data[i:i + 8] == stamp]
        if len(at) != stamps:
            raise ValueError(f'template: {len(at)} stamps found, {stamps} expected')
        self._sec = (np.array(at, dtype=np.intp) + 4) // 4

    @staticmethod
    def _find_once(data: bytes, pattern: bytes, align: int) -> int:
        first = data.find(pattern)
        if first < 0 or data.find(pattern, first + 1) >= 0 or (first - 4) % align:
            raise ValueError('template: a number is not found exactly once, aligned')
        return first

    def fill(self, stamp_ns: int, numbers: np.ndarray | Sequence[float]) -> bytes:
        """The message with every stamp ``stamp_ns`` and the numbers ``numbers`` (in template order)."""
        sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
        self._i32[self._sec] = sec
        self._u32[self._sec + 1] = nanosec
        self._f64[self._numbers] = numbers
        return self._buf[4:4 + self.size].tobytes()


class TfEncoder:
    """tf2_msgs/TFMessage of the fixed ``(parent, child)`` frames, from a step's stamp and poses: an
    (n, 7) array of translation and quaternion (x, y, z, w) per frame -- the bytes of :func:`tf_message`."""

    def __init__(self, frames: Sequence[tuple[str, str]]) -> None:
        self.frames = tuple(frames)
        values = sentinels(7 * len(self.frames)).reshape(-1, 7)
        data = tf_message(SENTINEL_STAMP_NS, [Transform(parent, child, tuple(v[:3]), tuple(v[3:]))
                                              for (parent, child), v in zip(self.frames, values)])
        self._template = CdrTemplate(data, values.size, len(self.frames))

    def encode(self, stamp_ns: int, poses: np.ndarray) -> bytes:
        return self._template.fill(stamp_ns, np.asarray(poses, dtype=float).reshape(-1))
