"""Labelled std_msgs/Float64MultiArray: the field names of a flat vector travel in the message.

Convention (docs/INTERFACES.md): ``layout.dim`` holds one MultiArrayDimension whose ``label`` is the
field names joined by ``,`` (``"theta,theta_dot,u_fp"``), ``size`` = ``stride`` = the number of fields,
and ``data_offset`` = 0.  Any ROS tool shows ``data[i]``; piperack tools (analysis, telemetry) read the
names back with :func:`decode_labels`.  Pure: usable with rclpy messages and rosbags-decoded ones alike.
"""
from __future__ import annotations

from typing import Iterable, Mapping, Sequence

SEPARATOR = ','


def encode_labels(names: Iterable[str]) -> str:
    names = list(names)
    for name in names:
        if not name or SEPARATOR in name or name.strip() != name:
            raise ValueError(f'invalid field name {name!r} (empty, padded or containing "{SEPARATOR}")')
    if len(set(names)) != len(names):
        raise ValueError(f'duplicate field names in {names}')
    return SEPARATOR.join(names)


def decode_labels(label: str) -> list[str]:
    return label.split(SEPARATOR) if label else []


def as_mapping(label: str, data: Sequence[float]) -> dict[str, float]:
    """Field name -> value for a decoded labelled array; raises ValueError if the sizes disagree."""
    names = decode_labels(label)
    if len(names) != len(data):
        raise ValueError(f'labelled array has {len(names)} labels but {len(data)} values')
    return {n: float(v) for n, v in zip(names, data)}


def fill_multiarray(msg, fields: Mapping[str, float], dim_factory) -> None:
    """Fill a Float64MultiArray-like ``msg`` from an ordered mapping (``dim_factory`` builds a
    MultiArrayDimension, so this works with rclpy's and rosbags' message classes)."""
    names = list(fields)
    dim = dim_factory()
    dim.label = encode_labels(names)
    dim.size = len(names)
    dim.stride = len(names)
    msg.layout.dim = [dim]
    msg.layout.data_offset = 0
    msg.data = [float(fields[n]) for n in names]
