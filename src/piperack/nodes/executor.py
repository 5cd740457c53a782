"""The nodes' executor: rclpy's single-threaded executor with a lean path for subscriptions and timers.

rclpy's ``SingleThreadedExecutor`` rebuilds its wait set from every entity of the node (subscriptions,
timers, the parameter services, the QoS event handlers of every publisher and subscription) on every
``spin_once`` and runs each callback through a task and a coroutine: on these machines about 0.5 ms
of CPU per message received, more than the controllers' own work per control period
(docs/PERFORMANCE.md, ``piperack.bench.transport_bench``).

:class:`LeanExecutor` keeps one wait set holding only the subscriptions, the timers and the two
guard conditions that wake it (its own, SIGINT), rebuilt only when the node's entities change, and
calls a ready callback directly.  Everything else — services (parameter requests), clients, guard
conditions of the node, waitables (QoS events) — is served by the base executor's own path at least
every ``slow_period_s`` of wall time (also while the node is otherwise idle), so no rclpy feature is
lost; only their latency is bounded by that period instead of immediate.

**Lazy subscriptions.**  A subscription the node needs no wake-up for is kept out of the wait set; its
samples are taken whenever the executor wakes for another reason and at least every drain period,
together with every sample of the woken subscriptions, and the callbacks of the samples taken at such a
moment run in the order the middleware received them (``received_timestamp`` of the MessageInfo).  A lazy sample
costs one take instead of a wake-up, a wait and a take — the wake-ups are most of a reception's CPU
(docs/PERFORMANCE.md).  ``lazy_types``: the subscriptions of these message types are lazy, drained
every ``LAZY_PERIOD_S`` (the nodes' /clock: it arrives just before the state that wakes them, and an
idle node still sees sim time advance within that period).  **Batched reception**
(``batch_period_s``, for the nodes that only record or watch: the recorder, the launcher's monitor,
the bridge): every subscription is lazy, drained every ``batch_period_s``; at most that much latency,
and the subscriptions' history must hold a period's samples (the series are 200 deep, the recorder's
1000).

**A request is taken only once its answer can be delivered.**  rmw_fastrtps sends a response only to a
client whose reply reader this participant's reply writer has matched, and waits at most the writer's
``max_blocking_time`` (100 ms) for that match (``__rmw_send_response``); otherwise the response is
dropped for good (rclpy warns ``failed to send response (timeout)``) and the client waits in vain.  The
client cannot see the server's side of discovery: its ``wait_for_service`` reports only what *its*
participant has matched.  A participant learns of a client's request writer and of its reply reader
from two separate discovery messages; when the reader's is lost or late (a loaded machine: the next
discovery heartbeat repairs it about 1 s later), a request can arrive and be taken first.  So a
service is put in the slow path's wait set only when, for every participant whose request writers on
``rq/<service>Request`` this participant knows, it also knows as many of that participant's reply
readers on ``rr/<service>Reply`` (the ROS graph; rmw's request header does not name the reader);
otherwise its requests stay queued in the middleware until a later visit.  The graph is told of a
discovered reader just before Fast DDS matches it with the local writers, on the same thread
(PDP::addReaderProxyData, then EDP::pairing_reader_proxy_with_any_local_writer), well within the
100 ms the response waits for the match.  A participant whose request writer is known without a reply
reader holds the service's requests back until its reader is discovered or its writer is gone
(``scripts/service_reply_race.py`` reproduces the lost first answer).

Semantics kept from rclpy: ``spin_once(timeout_sec)`` waits at most ``timeout_sec`` (not at all if
0; None or negative: until something is ready, or at most until the next slow-path visit) and runs the
callbacks that are ready (all of them, in node order, subscriptions before timers, where rclpy runs
one); a subscription callback taking two arguments gets the MessageInfo; an exception in a callback
propagates to the caller of ``spin_once``.
"""
from __future__ import annotations

import time
from collections import Counter
from contextlib import ExitStack

from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, ShutdownException, SingleThreadedExecutor, TimeoutException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.service import Service
from rclpy.subscription import Subscription
from rclpy.timer import Timer

# Parameter requests and QoS events wait at most this long; each visit builds rclpy's wait set of every
# entity (the services, and a QoS event handler per publisher and subscription), which at 10 Hz was a
# visible share of an otherwise idle node's CPU.
SLOW_PERIOD_S = 0.5
SLOW_CALLBACKS = 8  # per slow-path visit: services and events are rare; a burst waits one more period
LAZY_PERIOD_S = 0.02


class LeanExecutor(SingleThreadedExecutor):
    """rclpy's single-threaded executor with the lean path of the module text for subscriptions and timers."""

    def __init__(self, *, context=None, slow_period_s: float = SLOW_PERIOD_S,
                 batch_period_s: float | None = None, lazy_types: tuple[type, ...] = ()) -> None:
        super().__init__(context=context)   # first: rclpy's __del__ expects its fields even after a refusal
        if batch_period_s is not None and not batch_period_s > 0.0:
            raise ValueError(f'batch_period_s must be > 0 s or None, got {batch_period_s!r}')
        self._slow_period_s = slow_period_s
        self._batch_period_s = batch_period_s
        self._lazy_types = lazy_types
        self._drain_period_s = LAZY_PERIOD_S if batch_period_s is None else batch_period_s
        self._next_slow = 0.0
        self._next_drain = 0.0
        self._wait_set = None
        self._entities: tuple = ()
        self._subscriptions: list[Subscription] = []
        self._waited: list[Subscription] = []   # the subscriptions in the wait set
        self._lazy: list[Subscription] = []     # the others (module text)
        self._timers: list = []
        self._deliverable: dict[Service, frozenset[bytes]] = {}  # a service's request writers last found served

    # -- the wait set ------------------------------------------------------------------------------
    def _refresh(self) -> None:
        """Rebuild the wait set when the nodes' subscriptions or timers changed (rare)."""
        subs = [s for n in self.get_nodes() for s in n.subscriptions]
        timers = [t for n in self.get_nodes() for t in n.timers]
        key = tuple(id(e) for e in subs) + (None,) + tuple(id(e) for e in timers)
        if self._is_shutdown or (key == self._entities and self._wait_set is not None):
            return
        self._subscriptions, self._timers, self._entities = subs, timers, key
        self._lazy = [s for s in subs if self._batch_period_s is not None or issubclass(s.msg_type, self._lazy_types)]
        self._waited = [s for s in subs if s not in self._lazy]
        with self._context.handle:
            self._wait_set = _rclpy.WaitSet(len(self._waited), 2, len(timers), 0, 0, 0, self._context.handle)

    def _wait(self, timeout_ns: int) -> tuple[list, list]:
        """Wait for a subscription or a timer; the ready ones (subscriptions, timers)."""
        ws, guard, sigint = self._wait_set, self._guard, self._sigint_gc
        if ws is None or guard is None or sigint is None or self._is_shutdown:
            raise ShutdownException()
        # Every handle is held for the wait, as rclpy's executor does: shutdown() or destroy_node() from
        # another thread then frees them only once this wait is over.
        with ExitStack() as held:
            try:
                for handle in (ws, guard.handle, sigint.handle, *(s.handle for s in self._waited),
                               *(t.handle for t in self._timers)):
                    held.enter_context(handle)
            except InvalidHandle:
                raise ShutdownException() from None
            ws.clear_entities()
            for sub in self._waited:
                ws.add_subscription(sub.handle)
            for tmr in self._timers:
                ws.add_timer(tmr.handle)
            ws.add_guard_condition(guard.handle)
            ws.add_guard_condition(sigint.handle)
            ws.wait(timeout_ns)
            if self._is_shutdown:
                raise ShutdownException()
            if not self._context.ok():
                raise ExternalShutdownException()
            ready_subs = set(ws.get_ready_entities('subscription'))
            ready_timers = set(ws.get_ready_entities('timer'))
        return ([s for s in self._waited if s.handle.pointer in ready_subs],
                [t for t in self._timers if t.handle.pointer in ready_timers])

    # -- spinning ----------------------------------------------------------------------------------
    def can_execute(self, entity) -> bool:
        """The base executor's path never takes a subscription or a timer: they are the lean path's, so
        a sample is never run out of order (or through rclpy's task machinery) by a slow-path visit; a
        service only when its answers can be delivered (module text)."""
        if isinstance(entity, (Subscription, Timer)) or not super().can_execute(entity):
            return False
        return not isinstance(entity, Service) or self._answers_deliverable(entity)

    def _answers_deliverable(self, srv: Service) -> bool:
        """Whether this participant knows, for each participant whose request writers of ``srv`` it
        knows, as many of its reply readers (module text)."""
        node = next((n for n in self.get_nodes() if srv in n.services), None)
        if node is None:
            return True
        name = srv.service_name
        writers = frozenset(bytes(i.endpoint_gid)
                            for i in node.get_publishers_info_by_topic(f'rq{name}Request', no_mangle=True))
        if writers <= self._deliverable.get(srv, frozenset()):
            return True
        readers = Counter(bytes(i.endpoint_gid[:12])
                          for i in node.get_subscriptions_info_by_topic(f'rr{name}Reply', no_mangle=True))
        wanted = Counter(w[:12] for w in writers)
        if any(readers[prefix] < count for prefix, count in wanted.items()):
            return False
        self._deliverable[srv] = writers
        return True

    def _serve_slow(self) -> None:
        """The base executor's path for services, clients, guards and waitables (and anything else
        ready): up to SLOW_CALLBACKS callbacks without waiting."""
        self._next_slow = time.monotonic() + self._slow_period_s
        for _ in range(SLOW_CALLBACKS):
            try:
                handler, _entity, _node = self.wait_for_ready_callbacks(timeout_sec=0.0)
            except TimeoutException:
                return
            handler()
            if handler.exception() is not None:
                raise handler.exception()

    @staticmethod
    def _take_one(sub: Subscription) -> tuple | None:
        """One sample of ``sub`` and its MessageInfo, or None when its queue is empty."""
        with sub.handle:
            return sub.handle.take_message(sub.msg_type, sub.raw)

    @staticmethod
    def _call(sub: Subscription, taken: tuple) -> None:
        """The callback of ``sub``, with the MessageInfo when it takes two arguments (as rclpy does)."""
        if sub._callback_type is Subscription.CallbackType.MessageOnly:
            sub.callback(taken[0])
        else:
            sub.callback(*taken)

    def _take(self, sub: Subscription) -> None:
        """Take one sample of a ready subscription and call its callback."""
        taken = self._take_one(sub)
        if taken is not None:  # None: a spurious wake-up
            self._call(sub, taken)

    def _run_in_arrival_order(self, ready: list[Subscription]) -> None:
        """Every sample of the ready and of the lazy subscriptions, callbacks in the order the
        middleware received them (a sample arriving meanwhile waits for the next call)."""
        batch = []
        for sub in (*ready, *self._lazy):
            while (taken := self._take_one(sub)) is not None:
                batch.append((taken[1].get('received_timestamp', 0), len(batch), sub, taken))
        batch.sort(key=lambda item: item[:2])
        for _, _, sub, taken in batch:
            self._call(sub, taken)

    def spin_once(self, timeout_sec: float | None = None) -> None:
        now = time.monotonic()
        if now >= self._next_slow:
            self._serve_slow()
            now = time.monotonic()
        self._refresh()
        wait_s = max(0.0, self._next_slow - now)
        if self._lazy:
            wait_s = min(wait_s, max(0.0, self._next_drain - now))
        if timeout_sec is not None and timeout_sec >= 0:
            wait_s = min(timeout_sec, wait_s)
        subs, timers = self._wait(int(wait_s * 1e9))
        if self._lazy and (subs or time.monotonic() >= self._next_drain):
            self._next_drain = time.monotonic() + self._drain_period_s
            self._run_in_arrival_order(subs)
        else:
            for sub in subs:
                self._take(sub)
        for tmr in timers:
            with tmr.handle:
                if not tmr.handle.is_timer_ready():
                    continue
                tmr.handle.call_timer()
            tmr.callback()

    def drain(self) -> None:
        """Take and run every sample already received on every subscription, in arrival order, without
        waiting (a recorder's last samples before it closes its bag)."""
        self._refresh()
        self._run_in_arrival_order(self._waited)

    def spin(self) -> None:
        while self._context.ok() and not self._is_shutdown:
            self.spin_once()

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        """The base executor's shutdown, and the wait set released while the context still exists
        (freed after the context's shutdown, rcl would finalise it on a dead context)."""
        done = super().shutdown(timeout_sec)
        if self._wait_set is not None:
            self._wait_set.destroy_when_not_in_use()
            self._wait_set = None
        return done
