"""Routes of the Zenoh bridge, in the conventions of zenoh-bridge-ros2dds (pure: no rclpy, no zenoh).

What a route is (docs/ZENOH.md has worked examples):

* **key** — a ROS topic ``/a/b`` is published on the Zenoh key ``<namespace>/a/b`` with the namespace's
  leading ``/`` removed (namespace ``/`` gives ``a/b``), exactly as zenoh-bridge-ros2dds
  ``ros2_name_to_key_expr`` does.
* **payload** — the raw CDR bytes of the ROS message, 4-byte encapsulation header included.
* **liveliness token** — one per route, ``@/<zid>/@ros2_lv/MP/<key>/<type>/<qos>`` for a ROS→Zenoh
  route (``MS`` for Zenoh→ROS), ``/`` in key and type replaced by ``§``; ``<qos>`` is
  ``<keyless>:<reliability>:<durability>:<history kind>,<depth>:<user data>`` with the cyclone DDS
  enumeration ordinals and, since ROS 2 Iron, the USER_DATA ``typehash=RIHS01_<64 hex>;``.  The bridge
  itself is announced by ``@/<zid>/@ros2_lv``.
* **selection** — allow/deny lists of regular expressions, each matched against the *full* ROS name.
* **downsampling** — ``"<regex>=<Hz>"`` entries, first match wins, the regex searched anywhere in the
  name (zenoh-bridge-ros2dds ``pub_max_frequencies`` uses ``Regex::is_match``).
"""
from __future__ import annotations

import dataclasses
import re
import threading
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Generic, Literal, TypeVar

SLASH_REPLACEMENT = '§'
LIVELINESS_PREFIX = '@ros2_lv'

# cyclone DDS ordinals used in the token (dds_public_qosdefs.h), as zenoh-bridge-ros2dds writes them
RELIABILITY = {'best_effort': 0, 'reliable': 1}
DURABILITY = {'volatile': 0, 'transient_local': 1}
HISTORY = {'keep_last': 0, 'keep_all': 1}

ENDPOINT_PROTOCOLS = ('tcp', 'udp', 'tls', 'quic', 'ws', 'unixsock-stream')
_HOST_PORT = re.compile(r'^(?:\[(?P<v6>[0-9A-Fa-f:.]+)\]|(?P<host>[A-Za-z0-9.\-]+)):(?P<port>\d{1,5})$')
_ROS_TYPE = re.compile(r'^[A-Za-z][A-Za-z0-9_]*/msg/[A-Za-z][A-Za-z0-9_]*$')
_ROS_NAME = re.compile(r'^(/[A-Za-z_~{][A-Za-z0-9_{}]*)+$')


# --------------------------------------------------------------------------------------------- names
def escape_slashes(name: str) -> str:
    return name.replace('/', SLASH_REPLACEMENT)


def unescape_slashes(chunk: str) -> str:
    return chunk.replace(SLASH_REPLACEMENT, '/')


def check_namespace(namespace: str) -> str:
    """A bridge namespace is ``/`` or a ROS name (``/robot1``); raises ValueError otherwise."""
    if namespace != '/' and not _ROS_NAME.match(namespace):
        raise ValueError(f'namespace {namespace!r} must be "/" or a ROS name like "/robot1"')
    return namespace


def topic_to_key(namespace: str, topic: str) -> str:
    """Zenoh key of ROS topic ``topic`` under bridge ``namespace`` (``/r1``, ``/odom`` -> ``r1/odom``)."""
    if not _ROS_NAME.match(topic):
        raise ValueError(f'topic {topic!r} is not an absolute ROS name')
    check_namespace(namespace)
    return topic[1:] if namespace == '/' else f'{namespace[1:]}/{topic[1:]}'


def check_ros_type(ros_type: str) -> str:
    if not _ROS_TYPE.match(ros_type):
        raise ValueError(f'{ros_type!r} is not a ROS message type like "sensor_msgs/msg/JointState"')
    return ros_type


# ----------------------------------------------------------------------------------------- endpoints
def check_endpoint(endpoint: str) -> str:
    """Validate a Zenoh locator ``<protocol>/<host>:<port>[#<config>]``; raises ValueError if malformed."""
    locator = endpoint.split('#', 1)[0].split('?', 1)[0]
    proto, sep, address = locator.partition('/')
    if not sep or proto not in ENDPOINT_PROTOCOLS:
        raise ValueError(f'malformed endpoint {endpoint!r}: expected <protocol>/<host>:<port> with protocol '
                         f'one of {", ".join(ENDPOINT_PROTOCOLS)}')
    if proto == 'unixsock-stream':
        if not address:
            raise ValueError(f'malformed endpoint {endpoint!r}: missing socket path')
        return endpoint
    match = _HOST_PORT.match(address)
    if not match or not 0 < int(match['port']) < 65536:
        raise ValueError(f'malformed endpoint {endpoint!r}: expected {proto}/<host>:<port> with port 1..65535')
    return endpoint


# --------------------------------------------------------------------------------- selection, rates
def _compile(pattern: str, what: str) -> re.Pattern[str]:
    try:
        return re.compile(pattern)
    except re.error as exc:
        raise ValueError(f'invalid regular expression {pattern!r} in {what}: {exc}') from None


@dataclass(frozen=True)
class TopicFilter:
    """Allow/deny lists of regular expressions matched against the full ROS name.

    A name is selected if it fully matches an ``allow`` pattern and no ``deny`` pattern.
    zenoh-bridge-ros2dds accepts either an allow or a deny list; both together are allowed here and deny
    wins.  Each pattern is matched whole (``re.fullmatch``), also when it contains ``|``.
    """
    allow: tuple[re.Pattern[str], ...]
    deny: tuple[re.Pattern[str], ...]

    @classmethod
    def from_patterns(cls, allow: tuple[str, ...], deny: tuple[str, ...]) -> TopicFilter:
        return cls(tuple(_compile(p, 'allow') for p in allow), tuple(_compile(p, 'deny') for p in deny))

    def selects(self, name: str) -> bool:
        return (any(p.fullmatch(name) for p in self.allow)
                and not any(p.fullmatch(name) for p in self.deny))


@dataclass(frozen=True)
class RateLimit:
    pattern: re.Pattern[str]
    hz: float


def parse_rate_limits(entries: tuple[str, ...]) -> tuple[RateLimit, ...]:
    """Parse ``"<regex>=<Hz>"`` entries (split at the last ``=``); raises ValueError naming the entry."""
    limits = []
    for entry in entries:
        pattern, sep, hz_text = entry.rpartition('=')
        if not sep or not pattern:
            raise ValueError(f'{entry!r} is not of the form "<regex>=<Hz>"')
        try:
            hz = float(hz_text)
        except ValueError:
            raise ValueError(f'{entry!r}: {hz_text!r} is not a frequency in Hz') from None
        if not hz > 0.0 or hz == float('inf'):
            raise ValueError(f'{entry!r}: the frequency must be a positive finite number of Hz')
        limits.append(RateLimit(_compile(pattern, f'max_frequencies entry {entry!r}'), hz))
    return tuple(limits)


def max_frequency(limits: tuple[RateLimit, ...], name: str) -> float | None:
    """The first matching limit for ``name`` [Hz], or None (no downsampling)."""
    for limit in limits:
        if limit.pattern.search(name):
            return limit.hz
    return None


@dataclass
class RateLimiter:
    """Admit at most ``hz`` samples per second on average.

    Admission times sit on a grid of period 1/hz [s] (the next slot is the previous slot plus one
    period, re-anchored after a gap), so jitter in the input does not lower the output rate; a
    tolerance of 1 us absorbs floating-point rounding of the slots.
    """
    hz: float | None
    _next: float | None = None

    def admit(self, now: float) -> bool:
        if self.hz is None:
            return True
        period = 1.0 / self.hz
        if self._next is not None and now + 1e-6 < self._next:
            return False
        behind = self._next is None or now - self._next >= period
        self._next = (now if behind else self._next) + period  # type: ignore[operator]
        return True


# -------------------------------------------------------------------------------------------- tokens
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


# ------------------------------------------------------------------------------------------- config
@dataclass(frozen=True)
class BridgeConfig:
    """``zenoh_bridge_node.ros__parameters.bridge`` (config/zenoh_bridge.yaml documents every key).

    Units: periods in s, frequencies in Hz, queue sizes in samples.
    """
    mode: Literal['peer', 'client'] = 'peer'
    listen: tuple[str, ...] = ('tcp/127.0.0.1:7447',)
    connect: tuple[str, ...] = ()
    namespace: str = '/'
    allow: tuple[str, ...] = ('.*',)
    deny: tuple[str, ...] = ('/parameter_events', '/rosout')
    max_frequencies: tuple[str, ...] = ()
    zenoh_to_ros: tuple[str, ...] = ()
    subscription_depth: int = 100
    queue_size: int = 1000
    discovery_period: float = 0.5
    diagnostics_period: float = 1.0
    reconnect_period: float = 0.25
    connect_timeout: float = 5.0
    zenoh_config: str = ''

    def validate(self) -> None:
        for name in ('listen', 'connect'):
            for i, endpoint in enumerate(getattr(self, name)):
                try:
                    check_endpoint(endpoint)
                except ValueError as exc:
                    raise ValueError(f'{name}[{i}]: {exc}') from None
        if self.mode == 'client' and not self.connect:
            raise ValueError('connect: client mode needs at least one endpoint to connect to')
        for name in ('allow', 'deny'):
            for i, pattern in enumerate(getattr(self, name)):
                try:
                    _compile(pattern, name)
                except ValueError as exc:
                    raise ValueError(f'{name}[{i}]: {exc}') from None
        try:
            parse_rate_limits(self.max_frequencies)
        except ValueError as exc:
            raise ValueError(f'max_frequencies: {exc}') from None
        try:
            check_namespace(self.namespace)
        except ValueError as exc:
            raise ValueError(f'namespace: {exc}') from None
        for i, entry in enumerate(self.zenoh_to_ros):
            try:
                parse_zenoh_to_ros(entry)
            except ValueError as exc:
                raise ValueError(f'zenoh_to_ros[{i}]: {exc}') from None
        for name in ('subscription_depth', 'queue_size'):
            if getattr(self, name) < 1:
                raise ValueError(f'{name}: must be at least 1')
        for name in ('discovery_period', 'diagnostics_period', 'reconnect_period', 'connect_timeout'):
            if not getattr(self, name) > 0.0:
                raise ValueError(f'{name}: must be positive [s]')

    @property
    def topic_filter(self) -> TopicFilter:
        return TopicFilter.from_patterns(self.allow, self.deny)

    @property
    def rate_limits(self) -> tuple[RateLimit, ...]:
        return parse_rate_limits(self.max_frequencies)

    @property
    def writes_topics(self) -> tuple[tuple[str, str], ...]:
        """The Zenoh→ROS routes ``(topic, type)``: the only topics the bridge ever publishes into ROS."""
        return tuple(parse_zenoh_to_ros(e) for e in self.zenoh_to_ros)


def parse_zenoh_to_ros(entry: str) -> tuple[str, str]:
    """``"/topic=pkg/msg/Type"`` -> (topic, type); the type is required (the Zenoh side carries none)."""
    topic, sep, ros_type = entry.partition('=')
    if not sep or not ros_type:
        raise ValueError(f'{entry!r}: missing type, expected "/topic=pkg/msg/Type"')
    if not _ROS_NAME.match(topic):
        raise ValueError(f'{entry!r}: {topic!r} is not an absolute ROS name')
    check_ros_type(ros_type)
    return topic, ros_type


def zenoh_session_settings(mode: str, listen: tuple[str, ...], connect: tuple[str, ...],
                           reconnect_period: float, connect_timeout: float) -> dict[str, object]:
    """Zenoh configuration insertions (path -> JSON value) shared by bridge, router and telemetry.

    Multicast scouting is off: sessions meet only through configured endpoints, so parallel runs on one
    machine never join each other.  ``connect`` retries for ever with a short period, which is what makes
    a peer or client come back by itself after its router restarts.  A peer or router opens even when no
    endpoint answers yet (and keeps trying); a client cannot work without a router, so opening one fails
    after ``connect_timeout`` [s].
    """
    period_ms = max(1, int(round(reconnect_period * 1000)))
    return {
        'mode': mode,
        'listen/endpoints': list(listen),
        'connect/endpoints': list(connect),
        'connect/timeout_ms': max(1, int(round(connect_timeout * 1000))) if mode == 'client' else -1,
        'connect/exit_on_failure': False,
        'connect/retry': {'period_init_ms': period_ms, 'period_max_ms': 4 * period_ms,
                          'period_increase_factor': 2.0},
        'scouting/multicast/enabled': False,
        'timestamping/enabled': True,  # needed by the publication caches of latched routes
    }


# -------------------------------------------------------------------------------------------- queue
T = TypeVar('T')


@dataclass
class DropQueue(Generic[T]):
    """Bounded FIFO between the ROS executor and the Zenoh worker: ``put`` never blocks, it drops.

    ``put`` returns False (and counts a drop) when ``capacity`` items are waiting; control items
    (``put_control``) are never dropped and are served first.
    """
    capacity: int
    dropped: int = 0
    _items: deque[T] = field(default_factory=deque)
    _control: deque[object] = field(default_factory=deque)
    _cond: threading.Condition = field(default_factory=threading.Condition)

    def put(self, item: T) -> bool:
        with self._cond:
            if len(self._items) >= self.capacity:
                self.dropped += 1
                return False
            self._items.append(item)
            self._cond.notify()
            return True

    def put_control(self, item: object) -> None:
        with self._cond:
            self._control.append(item)
            self._cond.notify()

    def get(self, timeout: float) -> tuple[object | None, T | None]:
        """(control item, None) or (None, data item) or (None, None) after ``timeout`` [s]."""
        with self._cond:
            if not self._control and not self._items:
                self._cond.wait(timeout)
            if self._control:
                return self._control.popleft(), None
            if self._items:
                return None, self._items.popleft()
            return None, None

    def __len__(self) -> int:
        with self._cond:
            return len(self._items)


@dataclass
class RouteStats:
    """Counters of one route, reported on /diagnostics."""
    received: int = 0
    forwarded: int = 0
    downsampled: int = 0
    dropped: int = 0

    def as_dict(self) -> dict[str, int]:
        return dataclasses.asdict(self)
