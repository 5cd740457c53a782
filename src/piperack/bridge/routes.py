"""Routes of the Zenoh bridge, in the conventions of zenoh-bridge-ros2dds (pure: no rclpy, no zenoh).

What a route is (docs/ZENOH.md has worked examples):

* **key** — a ROS topic ``/a/b`` is published on the Zenoh key ``<namespace>/a/b`` with the namespace's
  leading ``/`` removed (namespace ``/`` gives ``a/b``), exactly as zenoh-bridge-ros2dds
  ``ros2_name_to_key_expr`` does.
* **payload** — the raw CDR bytes of the ROS message, 4-byte encapsulation header included.
* **liveliness token** — one per route (:mod:`piperack.bridge.tokens`).
* **selection** — allow/deny lists of regular expressions, each matched against the *full* ROS name.
* **downsampling** — ``"<regex>=<Hz>"`` entries, first match wins, the regex searched anywhere in the
  name (zenoh-bridge-ros2dds ``pub_max_frequencies`` uses ``Regex::is_match``).

The bridge's parameters are :mod:`piperack.bridge.config`, its queue towards Zenoh
:mod:`piperack.bridge.drop_queue`.
"""
from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass

_ROS_TYPE = re.compile(r'^[A-Za-z][A-Za-z0-9_]*/msg/[A-Za-z][A-Za-z0-9_]*$')
_ROS_NAME = re.compile(r'^(/[A-Za-z_~{][A-Za-z0-9_{}]*)+$')


# --------------------------------------------------------------------------------------------- names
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


def parse_zenoh_to_ros(entry: str) -> tuple[str, str]:
    """``"/topic=pkg/msg/Type"`` -> (topic, type); the type is required (the Zenoh side carries none)."""
    topic, sep, ros_type = entry.partition('=')
    if not sep or not ros_type:
        raise ValueError(f'{entry!r}: missing type, expected "/topic=pkg/msg/Type"')
    if not _ROS_NAME.match(topic):
        raise ValueError(f'{entry!r}: {topic!r} is not an absolute ROS name')
    check_ros_type(ros_type)
    return topic, ros_type


# --------------------------------------------------------------------------------- selection, rates
def compile_pattern(pattern: str, what: str) -> re.Pattern[str]:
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
        return cls(tuple(compile_pattern(p, 'allow') for p in allow), tuple(compile_pattern(p, 'deny') for p in deny))

    def selects(self, name: str) -> bool:
        return (any(p.fullmatch(name) for p in self.allow)
                and not any(p.fullmatch(name) for p in self.deny))


def split_pattern_entry(entry: str, value: str) -> tuple[str, str]:
    """``"<regex>=<value>"`` -> (regex, value text), split at the last ``=`` (a regex may hold ``=``);
    raises ValueError naming the entry."""
    pattern, sep, text = entry.rpartition('=')
    if not sep or not pattern:
        raise ValueError(f'{entry!r} is not of the form "<regex>=<{value}>"')
    return pattern, text


@dataclass(frozen=True)
class RateLimit:
    pattern: re.Pattern[str]
    hz: float


def parse_rate_limits(entries: tuple[str, ...]) -> tuple[RateLimit, ...]:
    """Parse ``"<regex>=<Hz>"`` entries (split at the last ``=``); raises ValueError naming the entry."""
    limits = []
    for entry in entries:
        pattern, hz_text = split_pattern_entry(entry, 'Hz')
        try:
            hz = float(hz_text)
        except ValueError:
            raise ValueError(f'{entry!r}: {hz_text!r} is not a frequency in Hz') from None
        if not hz > 0.0 or hz == float('inf'):
            raise ValueError(f'{entry!r}: the frequency must be a positive finite number of Hz')
        limits.append(RateLimit(compile_pattern(pattern, f'max_frequencies entry {entry!r}'), hz))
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


@dataclass
class RouteStats:
    """Counters of one route, reported on /diagnostics."""
    received: int = 0
    forwarded: int = 0
    downsampled: int = 0
    dropped: int = 0

    def as_dict(self) -> dict[str, int]:
        return dataclasses.asdict(self)
