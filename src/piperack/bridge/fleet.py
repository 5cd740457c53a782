"""Fleet view: every robot seen on a Zenoh router mesh, one row each (needs eclipse-zenoh and rosbags only).

A robot is a key prefix: its bridge publishes ``<robot>/plant/truth`` and ``<robot>/diagnostics``
(``<robot>`` is the bridge's ``namespace``, or the run's ``--namespace``, without the leading ``/``; a
bridge with namespace ``/`` gives the robot ``''``, shown as ``/``).  The view subscribes to
``**/plant/truth`` and ``**/diagnostics`` and to the bridges' route tokens, so one subscriber sees every
robot the router mesh carries (and zenoh's access control decides which ones a user may read).

State of a robot (:meth:`RobotRecord.state`):

* ``running`` — ground truth arrived less than ``stale_after_s`` ago and no fall;
* ``fell`` — the plant reported a fall (``fell`` field of /plant/truth), whatever the age;
* ``stale`` — no ground truth for ``stale_after_s`` (the robot, its bridge or the link is gone); its
  last values stay readable, its age is the time since the last sample;
* a robot whose route tokens all vanished (its bridge left the mesh: the router sees its session close at
  once) is ``stale`` at once and reported ``vanished``; a robot seen again is reported ``appeared`` again.

Diagnostics are aggregated per robot as a diagnostic aggregator does: the latest level of every status
name (OK 0, WARN 1, ERROR 2, STALE 3), the robot's level being the worst of them.
"""
from __future__ import annotations

import dataclasses
import json
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, TextIO

import zenoh
from rosbags.typesys import Stores, get_typestore

from piperack import interface, labels
from piperack.bridge.telemetry import draw_or_wait, open_live_figure, save_plot
from piperack.bridge.tokens import all_tokens_selector, parse_route_token

TRUTH_SUFFIX = interface.TRUTH              # 'plant/truth'
DIAGNOSTICS_SUFFIX = interface.DIAGNOSTICS  # 'diagnostics'
TRUTH_TYPE = 'std_msgs/msg/Float64MultiArray'
DIAGNOSTICS_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'
LEVEL_NAMES = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
DEFAULT_STALE_AFTER_S = 0.5


def robot_of(key: str, suffix: str) -> str | None:
    """The robot whose ``suffix`` topic is ``key`` (``'rover1/plant/truth'`` -> ``'rover1'``,
    ``'plant/truth'`` -> ``''``), None if ``key`` is not that topic of any robot."""
    if key == suffix:
        return ''
    head, sep, tail = key.rpartition('/' + suffix)
    return head if sep and not tail and head else None


def robot_of_route(key: str) -> str | None:
    """The robot a route key belongs to, if it is one of the fleet view's topics."""
    for suffix in (TRUTH_SUFFIX, DIAGNOSTICS_SUFFIX):
        robot = robot_of(key, suffix)
        if robot is not None:
            return robot
    return None


def display_name(robot: str) -> str:
    return '/' + robot


@dataclass(frozen=True)
class StatusEntry:
    """The latest status of one diagnostic name of a robot."""
    level: int
    message: str


@dataclass
class RobotRecord:
    """What the view knows of one robot.  Times are ``time.time()`` of reception [s]; ``t`` is the
    robot's sim time of its last ground truth [s]."""
    name: str
    first_seen: float
    zids: set[str] = field(default_factory=set)
    routes: set[str] = field(default_factory=set)    # announced route keys of the view's topics
    t: float | None = None
    theta: float | None = None          # support-pipe angle [rad] (/plant/truth ``theta``)
    force_N: float | None = None        # probe contact force [N] (``probe_force_z_N``)
    fell: bool = False
    truth_count: int = 0
    last_truth: float | None = None
    statuses: dict[str, StatusEntry] = field(default_factory=dict)
    last_diagnostics: float | None = None
    diagnostics_latency_s: float | None = None      # of the latest /diagnostics: bridge -> view [s]
    diagnostics_latency_max_s: float | None = None  # the worst so far [s]
    decode_errors: int = 0
    reported_stale: bool = False
    vanished: bool = False             # every route token retired (reported once)

    @property
    def level(self) -> int | None:
        return max((s.level for s in self.statuses.values()), default=None)

    @property
    def worst_status(self) -> str:
        """``name: message`` of the worst status ('' when none)."""
        if not self.statuses:
            return ''
        name, entry = max(self.statuses.items(), key=lambda kv: kv[1].level)
        return f'{name}: {entry.message}' if entry.message else name

    def age(self, now: float) -> float:
        """Time since the last ground truth (since first seen when none came) [s]."""
        return now - (self.last_truth if self.last_truth is not None else self.first_seen)

    def state(self, now: float, stale_after_s: float) -> str:
        if self.fell:
            return 'fell'
        gone = self.vanished or self.last_truth is None or self.age(now) > stale_after_s
        return 'stale' if gone else 'running'

    def row(self, now: float, stale_after_s: float) -> dict[str, Any]:
        """The robot's row as JSON-able values (the table, ``--json``)."""
        return {'robot': display_name(self.name), 'state': self.state(now, stale_after_s),
                'age_s': round(self.age(now), 3), 't': self.t, 'theta': self.theta, 'force_N': self.force_N,
                'diagnostics_level': self.level, 'diagnostics': self.worst_status,
                'diagnostics_latency_s': _rounded(self.diagnostics_latency_s),
                'diagnostics_latency_max_s': _rounded(self.diagnostics_latency_max_s),
                'samples': self.truth_count, 'announced': bool(self.routes)}


def _rounded(value: float | None) -> float | None:
    return None if value is None else round(value, 4)


Event = dict[str, Any]


class FleetState:
    """The fleet's records and the events that change them (pure: fed decoded values, no zenoh).

    Every method takes ``now`` (``time.time()`` [s]) and returns the events it caused, each
    ``{'event': 'appeared' | 'vanished' | 'stale' | 'running' | 'fell', 'robot': '/rover1', ...}``.
    """

    def __init__(self, stale_after_s: float = DEFAULT_STALE_AFTER_S) -> None:
        if not stale_after_s > 0.0:
            raise ValueError(f'stale_after_s must be positive, got {stale_after_s!r}')
        self.stale_after_s = stale_after_s
        self.robots: dict[str, RobotRecord] = {}

    def _robot(self, name: str, now: float, events: list[Event]) -> RobotRecord:
        record = self.robots.get(name)
        if record is None:
            record = self.robots[name] = RobotRecord(name, now)
            events.append({'event': 'appeared', 'robot': display_name(name)})
        return record

    def route_announced(self, key: str, zid: str, now: float) -> list[Event]:
        robot = robot_of_route(key)
        if robot is None:
            return []
        events: list[Event] = []
        record = self._robot(robot, now, events)
        if record.vanished:
            record.vanished = False
            events.append({'event': 'appeared', 'robot': display_name(robot)})
        record.routes.add(key)
        record.zids.add(zid)
        return events

    def route_retired(self, key: str, now: float) -> list[Event]:
        robot = robot_of_route(key)
        record = self.robots.get(robot) if robot is not None else None
        if record is None or key not in record.routes:
            return []
        record.routes.discard(key)
        if record.routes:
            return []
        record.vanished = True
        events = [{'event': 'vanished', 'robot': display_name(record.name), 'age_s': round(record.age(now), 3)}]
        return events + self.tick(now)

    def truth(self, robot: str, fields: dict[str, float], now: float) -> list[Event]:
        events: list[Event] = []
        record = self._robot(robot, now, events)
        was_stale = record.reported_stale
        record.t = fields.get('t')
        record.theta = fields.get('theta')
        record.force_N = fields.get('probe_force_z_N')
        fell = bool(fields.get('fell', 0.0))
        if fell and not record.fell:
            events.append({'event': 'fell', 'robot': display_name(robot), 't': record.t})
        record.fell = fell
        record.truth_count += 1
        record.last_truth = now
        record.reported_stale = False
        if was_stale:
            events.append({'event': 'running', 'robot': display_name(robot), 't': record.t})
        return events

    def diagnostics(self, robot: str, statuses: list[tuple[str, int, str]], now: float,
                    latency_s: float | None = None) -> list[Event]:
        """``statuses``: (name, level, message) of one DiagnosticArray; ``latency_s``: its time from the
        robot's bridge to the view [s] (the sample's zenoh timestamp), when it carries one."""
        events: list[Event] = []
        record = self._robot(robot, now, events)
        for name, level, message in statuses:
            record.statuses[name] = StatusEntry(level, message)
        record.last_diagnostics = now
        if latency_s is not None:
            record.diagnostics_latency_s = latency_s
            record.diagnostics_latency_max_s = max(latency_s, record.diagnostics_latency_max_s or latency_s)
        return events

    def tick(self, now: float) -> list[Event]:
        """Events of robots that became stale since the last tick."""
        events: list[Event] = []
        for record in self.robots.values():
            if not record.reported_stale and record.state(now, self.stale_after_s) == 'stale':
                record.reported_stale = True
                events.append({'event': 'stale', 'robot': display_name(record.name),
                               'age_s': round(record.age(now), 3), 't': record.t})
        return events

    def rows(self, now: float) -> list[dict[str, Any]]:
        return [self.robots[name].row(now, self.stale_after_s) for name in sorted(self.robots)]


def truth_fields(msg: Any) -> dict[str, float]:
    """The labelled /plant/truth array as ``{field: value}`` (rosbags-decoded message)."""
    dims = msg.layout.dim
    if not dims:
        raise ValueError('/plant/truth without its label dimension')
    return labels.as_mapping(dims[0].label, msg.data)


def diagnostic_statuses(msg: Any) -> list[tuple[str, int, str]]:
    """(name, level, message) of every status of a rosbags-decoded DiagnosticArray (``byte`` level:
    an int)."""
    return [(s.name, int(s.level), s.message) for s in msg.status]


class FleetMonitor:
    """The zenoh side of the view: route tokens and the two topics of every robot, decoded into a
    :class:`FleetState` under a lock.

    ``on_event(event)`` gets every event; ``on_truth(robot, fields, now)`` every decoded ground-truth
    sample (tests and recorders use it).  Callbacks run on zenoh's threads, serialised by the lock.
    """

    def __init__(self, session: zenoh.Session, stale_after_s: float = DEFAULT_STALE_AFTER_S,
                 on_event: Callable[[Event], None] | None = None,
                 on_truth: Callable[[str, dict[str, float], float], None] | None = None) -> None:
        self.state = FleetState(stale_after_s)
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.lock = threading.Lock()
        self.on_event = on_event or (lambda event: None)
        self.on_truth = on_truth or (lambda robot, fields, now: None)
        self._handles = [
            session.declare_subscriber(f'**/{TRUTH_SUFFIX}', self._on_truth),
            session.declare_subscriber(f'**/{DIAGNOSTICS_SUFFIX}', self._on_diagnostics),
            session.liveliness().declare_subscriber(all_tokens_selector(), self._on_token, history=True),
        ]

    def _emit(self, events: list[Event]) -> None:
        for event in events:
            self.on_event(event)

    def _on_token(self, sample: zenoh.Sample) -> None:
        try:
            announcement = parse_route_token(str(sample.key_expr))
        except ValueError:
            return  # not a route token of a bridge (or a malformed one): not a robot's route
        if announcement is None or announcement.kind != 'MP':
            return
        now = time.time()
        with self.lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._emit(self.state.route_announced(announcement.key, announcement.zid, now))
            else:
                self._emit(self.state.route_retired(announcement.key, now))

    def _decode(self, sample: zenoh.Sample, suffix: str, ros_type: str) -> tuple[str, Any] | None:
        robot = robot_of(str(sample.key_expr), suffix)
        if robot is None:
            return None
        try:
            return robot, self.typestore.deserialize_cdr(sample.payload.to_bytes(), ros_type)
        except Exception as exc:  # a corrupt payload is counted and reported, never fatal
            self._decode_error(robot, suffix, exc)
            return None

    def _decode_error(self, robot: str, suffix: str, exc: Exception) -> None:
        with self.lock:
            record = self.state.robots.get(robot)
            count = record.decode_errors + 1 if record is not None else 1
            if record is not None:
                record.decode_errors = count
            if count == 1:
                self.on_event({'event': 'undecodable', 'robot': display_name(robot), 'topic': suffix,
                               'error': str(exc)})

    def _on_truth(self, sample: zenoh.Sample) -> None:
        decoded = self._decode(sample, TRUTH_SUFFIX, TRUTH_TYPE)
        if decoded is None:
            return
        robot, msg = decoded
        try:
            fields = truth_fields(msg)
        except ValueError as exc:
            self._decode_error(robot, TRUTH_SUFFIX, exc)
            return
        now = time.time()
        with self.lock:
            self._emit(self.state.truth(robot, fields, now))
            self.on_truth(robot, fields, now)

    def _on_diagnostics(self, sample: zenoh.Sample) -> None:
        decoded = self._decode(sample, DIAGNOSTICS_SUFFIX, DIAGNOSTICS_TYPE)
        if decoded is None:
            return
        robot, msg = decoded
        now = time.time()
        # the bridges stamp every sample on reception from ROS (timestamping on): the alarm's age here
        latency = None if sample.timestamp is None else now - sample.timestamp.get_time().timestamp()
        with self.lock:
            self._emit(self.state.diagnostics(robot, diagnostic_statuses(msg), now, latency))

    def tick(self) -> list[dict[str, Any]]:
        """Report robots gone stale, then the current rows."""
        now = time.time()
        with self.lock:
            self._emit(self.state.tick(now))
            return self.state.rows(now)

    def records(self) -> dict[str, RobotRecord]:
        with self.lock:
            return {name: dataclasses.replace(r, zids=set(r.zids), routes=set(r.routes), statuses=dict(r.statuses))
                    for name, r in self.state.robots.items()}

    def close(self) -> None:
        for handle in self._handles:
            handle.undeclare()


# ---------------------------------------------------------------------------------------- outputs
def _number(value: float | None, fmt: str) -> str:
    return '-' if value is None else format(value, fmt)


def render_fleet_table(rows: list[dict[str, Any]]) -> str:
    """One line per robot: name, state (with the age of a stale robot), sim time, theta, force,
    diagnostics level, the latest diagnostics' latency, ground-truth samples received, worst status."""
    header = (f'{"robot":<12} {"state":<14} {"t [s]":>8} {"theta [rad]":>12} {"force [N]":>10} '
              f'{"diag":<6} {"lat [s]":>7} {"samples":>8}  worst status')
    lines = [header, '-' * len(header)]
    for row in rows:
        state = row['state'] + (f' {row["age_s"]:.1f}s' if row['state'] == 'stale' else '')
        if not row['announced']:
            state += ' (gone)'
        level = '-' if row['diagnostics_level'] is None else LEVEL_NAMES.get(row['diagnostics_level'], '?')
        lines.append(f'{row["robot"]:<12} {state:<14} {_number(row["t"], ".2f"):>8} '
                     f'{_number(row["theta"], ".5f"):>12} {_number(row["force_N"], ".3f"):>10} {level:<6} '
                     f'{_number(row["diagnostics_latency_s"], ".3f"):>7} {row["samples"]:>8}  {row["diagnostics"]}')
    return '\n'.join(lines)


class FleetPlot:
    """theta [rad] and probe force [N] of every robot against receive time: two axes, one line a robot."""

    def __init__(self, history: int = 3000) -> None:
        self.history = history
        self.series: dict[str, tuple[deque[float], deque[float], deque[float]]] = {}
        self.lock = threading.Lock()

    def __call__(self, robot: str, fields: dict[str, float], now: float) -> None:
        with self.lock:
            times, theta, force = self.series.setdefault(
                robot, tuple(deque(maxlen=self.history) for _ in range(3)))  # type: ignore[arg-type]
            times.append(now)
            theta.append(fields.get('theta', float('nan')))
            force.append(fields.get('probe_force_z_N', float('nan')))

    def draw(self, figure: Any) -> None:
        with self.lock:
            items = sorted((robot, list(t), list(th), list(f)) for robot, (t, th, f) in self.series.items())
        figure.clear()
        axes = figure.subplots(2, 1, sharex=True)
        t0 = min((t[0] for _, t, _, _ in items if t), default=0.0)
        for robot, times, theta, force in items:
            rel = [t - t0 for t in times]
            axes[0].plot(rel, theta, label=display_name(robot))
            axes[1].plot(rel, force, label=display_name(robot))
        axes[0].set_ylabel('theta [rad]')
        axes[1].set_ylabel('probe force [N]')
        axes[1].set_xlabel('receive time [s]')
        if items:
            axes[0].legend(fontsize=7, loc='upper right')
        figure.tight_layout()


def watch(open_monitor: Callable[[Callable[[Event], None], Callable[[str, dict[str, float], float], None]],
                                 FleetMonitor],
          mode: str, timeout: float, out: TextIO = sys.stdout, refresh: float = 0.2, plot_file: str = '',
          live_plot: bool = False, stop: threading.Event | None = None) -> int:
    """Run the fleet view until ``timeout`` [s] (0: until interrupted) or until ``stop`` is set (a program
    that embeds the view ends it so), refreshing every ``refresh`` [s].

    ``mode`` 'table': the live table, events as ``# /rover1 appeared`` lines; 'json': every refresh one
    JSON line per robot (its row plus ``wall`` [s]), events as JSON lines with an ``event`` key.
    """
    lock = threading.Lock()

    def on_event(event: Event) -> None:
        with lock:
            if mode == 'json':
                out.write(json.dumps(dict(event, wall=time.time()), allow_nan=True) + '\n')
            else:
                details = ' '.join(f'{k}={v}' for k, v in event.items() if k not in ('event', 'robot'))
                out.write(f'# {event["robot"]} {event["event"]} {details}'.rstrip() + '\n')
            out.flush()

    plot = FleetPlot() if (plot_file or live_plot) else None
    monitor = open_monitor(on_event, plot or (lambda robot, fields, now: None))
    figure = open_live_figure('piperack fleet') if live_plot else None
    start = time.monotonic()
    try:
        while (not timeout or time.monotonic() - start < timeout) and not (stop is not None and stop.is_set()):
            rows = monitor.tick()
            with lock:
                if mode == 'json':
                    wall = time.time()
                    for row in rows:
                        out.write(json.dumps(dict(row, wall=wall), allow_nan=True) + '\n')
                else:
                    out.write('\x1b[2J\x1b[H' if out.isatty() else '\n')
                    out.write(render_fleet_table(rows) + '\n')
                out.flush()
            draw_or_wait(plot, figure, refresh, time.sleep)
    finally:
        monitor.close()
    if plot_file and plot is not None:
        save_plot(plot, plot_file, (9, 6))
    return 0
