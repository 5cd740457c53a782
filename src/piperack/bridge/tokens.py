"""Liveliness tokens of the bridge's routes, as zenoh-bridge-ros2dds writes them (pure: no zenoh).

One token per route, ``@/<zid>/@ros2_lv/MP/<key>/<type>/<qos>`` for a ROS→Zenoh route (``MS`` for
Zenoh→ROS), ``/`` in key and type replaced by ``§``; ``<qos>`` is
``<keyless>:<reliability>:<durability>:<history kind>,<depth>:<user data>`` with the cyclone DDS
enumeration ordinals and, since ROS 2 Iron, the USER_DATA ``typehash=RIHS01_<64 hex>;``.  The bridge
itself is announced by ``@/<zid>/@ros2_lv``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from piperack.bridge.routes import check_ros_type

SLASH_REPLACEMENT = '§'
LIVELINESS_PREFIX = '@ros2_lv'

# cyclone DDS ordinals used in the token (dds_public_qosdefs.h), as zenoh-bridge-ros2dds writes them
RELIABILITY = {'best_effort': 0, 'reliable': 1}
DURABILITY = {'volatile': 0, 'transient_local': 1}
HISTORY = {'keep_last': 0, 'keep_all': 1}


def escape_slashes(name: str) -> str:
    return name.replace('/', SLASH_REPLACEMENT)


def unescape_slashes(chunk: str) -> str:
    return chunk.replace(SLASH_REPLACEMENT, '/')


@dataclass(frozen=True)
class QosKey:
    """The ``<qos>`` chunk of a route token (zenoh-bridge-ros2dds ``qos_to_key_expr``).

    ``None`` fields are written empty (DDS default); ``type_hash`` goes into USER_DATA as ROS 2 Jazzy's
    rmw does: ``typehash=RIHS01_<hex>;``.
    """
    reliability: Literal['best_effort', 'reliable'] | None = 'reliable'
    durability: Literal['volatile', 'transient_local'] | None = 'volatile'
    history: Literal['keep_last', 'keep_all'] | None = 'keep_last'
    depth: int = 10
    type_hash: str | None = None
    keyless: bool = True

    def to_key_expr(self) -> str:
        parts = ['' if self.keyless else 'K',
                 '' if self.reliability is None else str(RELIABILITY[self.reliability]),
                 '' if self.durability is None else str(DURABILITY[self.durability]),
                 '' if self.history is None else f'{HISTORY[self.history]},{self.depth}']
        if self.type_hash is not None:
            parts.append(f'typehash={self.type_hash};')
        return ':'.join(parts)

    @classmethod
    def parse(cls, chunk: str) -> QosKey:
        elts = chunk.split(':')
        if len(elts) < 4:
            raise ValueError(f'QoS chunk {chunk!r}: at least 4 ":"-separated elements expected')
        history, depth = None, 0
        if elts[3]:
            kind, sep, depth_text = elts[3].partition(',')
            if not sep or not depth_text.lstrip('-').isdigit():
                raise ValueError(f'QoS chunk {chunk!r}: history must be "<kind>,<depth>"')
            history, depth = _ordinal_name(HISTORY, kind, 'history kind', chunk), int(depth_text)
        type_hash = None
        user_data = ':'.join(elts[4:])
        for prop in user_data.split(';'):
            if prop.startswith('typehash='):
                type_hash = prop[len('typehash='):]
        return cls(_ordinal_name(RELIABILITY, elts[1], 'reliability', chunk),
                   _ordinal_name(DURABILITY, elts[2], 'durability', chunk),
                   history, depth, type_hash, keyless=elts[0] != 'K')


def _ordinal_name(table: dict[str, int], text: str, what: str, chunk: str) -> Any:
    if not text:
        return None
    for name, ordinal in table.items():
        if str(ordinal) == text:
            return name
    raise ValueError(f'QoS chunk {chunk!r}: unknown {what} {text!r}')


RouteKind = Literal['MP', 'MS']


@dataclass(frozen=True)
class Announcement:
    """A parsed route token: who (zid) offers which key with which ROS type and QoS."""
    kind: RouteKind
    zid: str
    key: str
    ros_type: str
    qos: QosKey


def plugin_token(zid: str) -> str:
    """The bridge's own liveliness token ``@/<zid>/@ros2_lv``."""
    return f'@/{zid}/{LIVELINESS_PREFIX}'


def route_token(kind: RouteKind, zid: str, key: str, ros_type: str, qos: QosKey) -> str:
    """``@/<zid>/@ros2_lv/<MP|MS>/<key §>/<type §>/<qos>`` for a ROS→Zenoh (MP) or Zenoh→ROS (MS) route."""
    check_ros_type(ros_type)
    return (f'@/{zid}/{LIVELINESS_PREFIX}/{kind}/{escape_slashes(key)}/{escape_slashes(ros_type)}/'
            f'{qos.to_key_expr()}')


def all_tokens_selector(zid: str = '*') -> str:
    return f'@/{zid}/{LIVELINESS_PREFIX}/**'


def parse_route_token(key_expr: str) -> Announcement | None:
    """Parse an MP/MS route token; None for other ``@ros2_lv`` tokens (plugin, services, actions)."""
    parts = key_expr.split('/')
    if len(parts) != 7 or parts[0] != '@' or parts[2] != LIVELINESS_PREFIX or parts[3] not in ('MP', 'MS'):
        return None
    kind: RouteKind = 'MP' if parts[3] == 'MP' else 'MS'
    return Announcement(kind, parts[1], unescape_slashes(parts[4]), unescape_slashes(parts[5]),
                        QosKey.parse(parts[6]))
