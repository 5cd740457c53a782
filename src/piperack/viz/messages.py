"""The viewer's ROS 2 messages as CDR bytes, through rosbags' Jazzy typestore (no rclpy).

rclpy has no tf2_msgs among the Jazzy wheels, so every message of the viewer (tf2_msgs/TFMessage,
visualization_msgs/MarkerArray, std_msgs/String) is built and serialised here, and the contract
messages it reads (joint states, odometry, wrench, path) are decoded here: the recorder, ``piperack bag
augment`` and the Foxglove node share these bytes.  :func:`schema` gives the ``ros2msg`` definition
text a Foxglove channel or an MCAP schema carries.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from rosbags.typesys import Stores, get_typestore

from piperack.viz.frames import Transform

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
T = TYPESTORE.types
TF = 'tf2_msgs/msg/TFMessage'
MARKERS = 'visualization_msgs/msg/MarkerArray'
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
