"""Remote telemetry client: needs only eclipse-zenoh and rosbags (no ROS install).

It discovers routes and their types from the liveliness tokens of zenoh-bridge-ros2dds-shaped bridges
(``@/<zid>/@ros2_lv/MP/<key>/<type>/<qos>``, :mod:`piperack.bridge.routes`), subscribes to each key,
and decodes the CDR payloads with the rosbags Jazzy typestore.  A type the typestore does not know is
reported once and counted, never fatal.  Output: a live table (rates, last values), JSON lines, or a
live matplotlib plot of the leading numeric fields.
"""
from __future__ import annotations

import dataclasses
import json
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol, TextIO

import numpy as np
import zenoh
import zenoh.ext
from rosbags.typesys import Stores, get_typestore

from piperack.bridge.tokens import Announcement, all_tokens_selector, parse_route_token

RATE_WINDOW_S = 2.0


def to_plain(value: Any) -> Any:
    """A decoded rosbags message as JSON-able nested dicts/lists (numpy arrays become lists).

    rosbags keeps a message's constants as upper-case dataclass fields (ROS 2 requires constant names
    in upper case, field names in lower case): they are left out, as is ``__msgtype__``.
    """
    if dataclasses.is_dataclass(value):
        return {f.name: to_plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if f.name != '__msgtype__' and not f.name.isupper()}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [to_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def numeric_leaves(value: Any, prefix: str = '') -> list[tuple[str, float]]:
    """Flatten plain values to ``(path, number)`` pairs, in field order (``position[0]``, ``pose.x``)."""
    out: list[tuple[str, float]] = []
    if isinstance(value, dict):
        for key, item in value.items():
            out += numeric_leaves(item, f'{prefix}.{key}' if prefix else key)
    elif isinstance(value, list):
        for i, item in enumerate(value):
            out += numeric_leaves(item, f'{prefix}[{i}]')
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        out.append((prefix, float(value)))
    return out


@dataclass
class TopicState:
    """What the client knows of one route."""
    key: str
    topic: str
    ros_type: str
    zid: str
    type_hash: str | None
    alive: bool = True
    decodable: bool = True
    count: int = 0
    errors: int = 0
    last: dict[str, Any] | None = None
    last_stamp: float | None = None
    times: deque[float] = field(default_factory=lambda: deque(maxlen=4096))

    def rate(self, now: float) -> float:
        """Receive rate over the last RATE_WINDOW_S seconds [Hz]."""
        recent = [t for t in self.times if now - t <= RATE_WINDOW_S]
        if len(recent) < 2:
            return 0.0
        return (len(recent) - 1) / max(recent[-1] - recent[0], 1e-9)


Sample = dict[str, Any]


class TelemetryClient:
    """Discovers routes from liveliness tokens and decodes their samples.

    ``topics``: ROS names or keys to keep (empty = all).  ``on_sample(sample)`` gets every decoded
    sample ``{'topic', 'key', 'type', 'zid', 't', 'msg'}``; ``on_event(text)`` gets discovery reports
    (new route, lost route, unknown type).  Callbacks run on Zenoh's threads, serialised by a lock.
    """

    def __init__(self, session: zenoh.Session, topics: tuple[str, ...] = (),
                 on_sample: Callable[[Sample], None] | None = None,
                 on_event: Callable[[str], None] | None = None) -> None:
        self.session = session
        self.wanted = {t.lstrip('/') for t in topics}
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.states: dict[str, TopicState] = {}
        self.lock = threading.Lock()
        self.on_sample = on_sample or (lambda sample: None)
        self.on_event = on_event or (lambda text: None)
        self._subscribers: dict[str, zenoh.Subscriber | zenoh.ext.AdvancedSubscriber] = {}
        self._tokens = session.liveliness().declare_subscriber(all_tokens_selector(), self._on_token,
                                                               history=True)

    def _on_token(self, sample: zenoh.Sample) -> None:
        try:
            announcement = parse_route_token(str(sample.key_expr))
        except ValueError as exc:
            self._event(f'ignored malformed token {sample.key_expr}: {exc}')
            return
        if announcement is None or announcement.kind != 'MP':
            return
        if self.wanted and announcement.key not in self.wanted:
            return
        if sample.kind == zenoh.SampleKind.PUT:
            self._add(announcement)
        else:
            with self.lock:
                state = self.states.get(announcement.key)
                if state is not None:
                    state.alive = False
            self._event(f'route lost: /{announcement.key}')

    def _add(self, a: Announcement) -> None:
        with self.lock:
            state = self.states.get(a.key)
            if state is not None:
                state.alive = True
                return
            decodable = a.ros_type in self.typestore.types
            self.states[a.key] = TopicState(a.key, '/' + a.key, a.ros_type, a.zid, a.qos.type_hash,
                                            decodable=decodable)
        if decodable:
            self._event(f'route: /{a.key} [{a.ros_type}] from {a.zid}')
        else:
            self._event(f'unknown type {a.ros_type} for /{a.key}: samples counted, not decoded')
        if a.qos.durability == 'transient_local':  # latched: fetch what the bridge cached
            subscriber = zenoh.ext.declare_advanced_subscriber(
                self.session, a.key, self._on_data, history=zenoh.ext.HistoryConfig(detect_late_publishers=True))
        else:
            subscriber = self.session.declare_subscriber(a.key, self._on_data)
        with self.lock:
            self._subscribers[a.key] = subscriber

    def _on_data(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        now = time.time()
        with self.lock:
            state = self.states.get(key)
            if state is None:
                return
            state.count += 1
            state.times.append(now)
            if not state.decodable:
                return
            try:
                msg = self.typestore.deserialize_cdr(sample.payload.to_bytes(), state.ros_type)
            except Exception as exc:  # a corrupt or mismatched payload is reported, not fatal
                state.errors += 1
                if state.errors == 1:
                    self.on_event(f'cannot decode /{key} as {state.ros_type}: {exc}')
                return
            plain = to_plain(msg)
            state.last = plain
            stamp = plain.get('header', {}).get('stamp') if isinstance(plain, dict) else None
            state.last_stamp = stamp['sec'] + 1e-9 * stamp['nanosec'] if stamp else None
            # 'sent': the publisher's Zenoh timestamp (our bridge's: reception from ROS), unlike 't' not
            # delayed by this process's own scheduling
            sent = None if sample.timestamp is None else sample.timestamp.get_time().timestamp()
            self.on_sample({'topic': state.topic, 'key': key, 'type': state.ros_type, 'zid': state.zid,
                            't': now, 'sent': sent, 'msg': plain})

    def _event(self, text: str) -> None:
        with self.lock:
            self.on_event(text)

    def snapshot(self) -> list[TopicState]:
        with self.lock:
            return [dataclasses.replace(s, times=deque(s.times)) for s in self.states.values()]

    def close(self) -> None:
        self._tokens.undeclare()
        with self.lock:
            subscribers = list(self._subscribers.values())
        for subscriber in subscribers:
            subscriber.undeclare()


# ---------------------------------------------------------------------------------------- outputs
def format_values(plain: dict[str, Any] | None, limit: int = 4) -> str:
    if plain is None:
        return '-'
    leaves = [(p, v) for p, v in numeric_leaves(plain) if not p.startswith('header.')]
    return ', '.join(f'{p}={v:.4g}' for p, v in leaves[:limit])


def render_table(states: list[TopicState], now: float) -> str:
    """The live table: one row per route (topic, type, rate [Hz], samples, last values)."""
    header = f'{"topic":<24} {"type":<34} {"rate Hz":>8} {"samples":>8}  last values'
    rows = [header, '-' * len(header)]
    for s in sorted(states, key=lambda s: s.topic):
        status = '' if s.alive else ' (lost)'
        values = format_values(s.last) if s.decodable else 'unknown type: not decoded'
        rows.append(f'{s.topic + status:<24} {s.ros_type:<34} {s.rate(now):>8.1f} {s.count:>8}  {values}')
    return '\n'.join(rows)


class JsonLines:
    """One JSON object per decoded sample on ``out``."""

    def __init__(self, out: TextIO) -> None:
        self.out = out

    def __call__(self, sample: Sample) -> None:
        self.out.write(json.dumps(sample, allow_nan=True) + '\n')
        self.out.flush()


class PlotBuffer:
    """Time series of the leading numeric fields of each topic, for the live plot."""

    def __init__(self, fields_per_topic: int = 3, history: int = 2000) -> None:
        self.fields_per_topic = fields_per_topic
        self.series: dict[str, tuple[deque[float], dict[str, deque[float]]]] = {}
        self.history = history
        self.lock = threading.Lock()

    def __call__(self, sample: Sample) -> None:
        leaves = [(p, v) for p, v in numeric_leaves(sample['msg']) if not p.startswith('header.')]
        with self.lock:
            times, values = self.series.setdefault(sample['topic'], (deque(maxlen=self.history), {}))
            times.append(sample['t'])
            for path, value in leaves[:self.fields_per_topic]:
                values.setdefault(path, deque(maxlen=self.history)).append(value)

    def draw(self, figure: Any) -> None:
        with self.lock:
            items = sorted((t, list(ts), {p: list(v) for p, v in vs.items()})
                           for t, (ts, vs) in self.series.items())
        figure.clear()
        for i, (topic, times, values) in enumerate(items):
            ax = figure.add_subplot(max(len(items), 1), 1, i + 1)
            t0 = times[0] if times else 0.0
            for path, ys in values.items():
                n = min(len(times), len(ys))
                ax.plot([t - t0 for t in times[-n:]], ys[-n:], label=path)
            ax.set_title(topic, fontsize=9)
            ax.set_xlabel('receive time [s]')
            ax.legend(fontsize=7, loc='upper left')
        figure.tight_layout()


def print_events(out: TextIO) -> Callable[[str], None]:
    def event(text: str) -> None:
        out.write(f'# {text}\n')
        out.flush()
    return event


class Drawable(Protocol):
    def draw(self, figure: Any) -> None: ...


def open_live_figure(title: str) -> Any:
    """An interactive matplotlib figure (pyplot imported only for a live plot)."""
    import matplotlib.pyplot as plt
    plt.ion()
    return plt.figure(title)


def draw_or_wait(plot: Drawable | None, figure: Any, refresh: float, wait: Callable[[float], object]) -> None:
    """Redraw the live plot and let its GUI run for ``refresh`` [s], or just ``wait(refresh)``."""
    if figure is not None and plot is not None:
        import matplotlib.pyplot as plt
        plot.draw(figure)
        plt.pause(refresh)
    else:
        wait(refresh)


def save_plot(plot: Drawable, path: str, size: tuple[float, float]) -> None:
    from matplotlib.figure import Figure  # no pyplot: renders headless with Agg
    still = Figure(figsize=size)
    plot.draw(still)
    still.savefig(path, dpi=80)


def stream(client_factory: Callable[[Callable[[Sample], None], Callable[[str], None]], TelemetryClient],
           mode: str, count: int, timeout: float, out: TextIO = sys.stdout, plot_file: str = '',
           live_plot: bool = False, refresh: float = 0.5) -> int:
    """Run the client until ``count`` samples (0 = unbounded) or ``timeout`` [s] (0 = none).

    Returns 0 when the count was reached (or none was asked), 1 otherwise.
    """
    done = threading.Event()
    received = [0]
    plot = PlotBuffer() if (plot_file or live_plot) else None
    json_out = JsonLines(out) if mode == 'json' else None

    def on_sample(sample: Sample) -> None:
        received[0] += 1
        if json_out is not None:
            json_out(sample)
        if plot is not None:
            plot(sample)
        if count and received[0] >= count:
            done.set()

    events_out = sys.stderr if mode == 'json' else out
    client = client_factory(on_sample, print_events(events_out))
    start = time.monotonic()
    figure = open_live_figure('piperack telemetry') if live_plot else None
    try:
        while not done.is_set():
            if timeout and time.monotonic() - start >= timeout:
                break
            if mode == 'table':
                out.write('\x1b[2J\x1b[H' if out.isatty() else '\n')
                out.write(render_table(client.snapshot(), time.time()) + '\n')
                out.flush()
            draw_or_wait(plot, figure, refresh, done.wait)
    finally:
        client.close()
    if mode == 'table':
        out.write(render_table(client.snapshot(), time.time()) + '\n')
    if plot_file and plot is not None:
        save_plot(plot, plot_file, (9, 7))
    return 0 if not count or received[0] >= count else 1
