"""Parameters of the Zenoh bridge (``zenoh_bridge_node: bridge:``) and the Zenoh session settings every
session of piperack shares (bridge, router, telemetry); endpoints validated (pure: no zenoh)."""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from piperack.bridge.drop_queue import DropPolicy
from piperack.bridge.routes import (
    RateLimit,
    TopicFilter,
    check_namespace,
    compile_pattern,
    parse_rate_limits,
    parse_zenoh_to_ros,
    split_pattern_entry,
)

# zenoh's priorities, highest first (zenoh.Priority members, lower-case); routes default to 'data'
PRIORITIES = ('real_time', 'interactive_high', 'interactive_low', 'data_high', 'data', 'data_low', 'background')
DEFAULT_PRIORITY = 'data'
ENDPOINT_PROTOCOLS = ('tcp', 'udp', 'tls', 'quic', 'ws', 'unixsock-stream')
_HOST_PORT = re.compile(r'^(?:\[(?P<v6>[0-9A-Fa-f:.]+)\]|(?P<host>[A-Za-z0-9.\-]+)):(?P<port>\d{1,5})$')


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


# ---------------------------------------------------------------------------------------- priorities
@dataclass(frozen=True)
class PriorityRule:
    pattern: re.Pattern[str]
    priority: str


def parse_priorities(entries: tuple[str, ...]) -> tuple[PriorityRule, ...]:
    """Parse ``"<regex>=<priority>"`` entries (split at the last ``=``, priority one of
    :data:`PRIORITIES`); raises ValueError naming the entry."""
    rules = []
    for i, entry in enumerate(entries):
        try:
            pattern, name = split_pattern_entry(entry, 'priority')
        except ValueError as exc:
            raise ValueError(f'[{i}]: {exc}') from None
        if name not in PRIORITIES:
            raise ValueError(f'[{i}]: {entry!r}: unknown zenoh priority {name!r}, expected one of '
                             f'{", ".join(PRIORITIES)}')
        try:
            rules.append(PriorityRule(compile_pattern(pattern, f'entry {entry!r}'), name))
        except ValueError as exc:
            raise ValueError(f'[{i}]: {exc}') from None
    return tuple(rules)


def route_priority(rules: tuple[PriorityRule, ...], name: str) -> str:
    """The priority of topic ``name``: the first rule whose regex is found in it, else 'data'."""
    for rule in rules:
        if rule.pattern.search(name):
            return rule.priority
    return DEFAULT_PRIORITY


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
    priorities: tuple[str, ...] = ('/diagnostics=interactive_high',)
    drop_policy: DropPolicy = 'oldest'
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
                    compile_pattern(pattern, name)
                except ValueError as exc:
                    raise ValueError(f'{name}[{i}]: {exc}') from None
        try:
            parse_rate_limits(self.max_frequencies)
        except ValueError as exc:
            raise ValueError(f'max_frequencies: {exc}') from None
        try:
            parse_priorities(self.priorities)
        except ValueError as exc:
            raise ValueError(f'priorities{exc}') from None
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
    def priority_rules(self) -> tuple[PriorityRule, ...]:
        return parse_priorities(self.priorities)

    @property
    def lanes(self) -> tuple[str, ...]:
        """The priorities the bridge gives a lane (queue + thread) each, highest first: 'data' and every
        priority a rule names."""
        named = {DEFAULT_PRIORITY, *(rule.priority for rule in self.priority_rules)}
        return tuple(p for p in PRIORITIES if p in named)

    @property
    def writes_topics(self) -> tuple[tuple[str, str], ...]:
        """The Zenoh→ROS routes ``(topic, type)``: the only topics the bridge ever publishes into ROS."""
        return tuple(parse_zenoh_to_ros(e) for e in self.zenoh_to_ros)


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
