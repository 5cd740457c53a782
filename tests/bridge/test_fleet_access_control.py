"""Access per robot (config/zenoh/fleet_router_acl.json5) through a real `piperack zenoh-router`: each
monitoring user reads its own robot's keys and route tokens and nothing of the other robot's.

Zenoh's refusals are silent (the router simply does not route), so each refusal is shown beside a
delivery: both monitors subscribe to both robots (``rover1/**``, ``rover2/**``) and run the fleet view
(``piperack.bridge.fleet``: ``**/plant/truth``, every route token) while both robots publish; each gets
its own robot's samples and tokens only, so the samples and tokens refused to one monitor are flowing to
the other at the same time.  The robots are plain zenoh sessions with the bridges' credentials,
publishing the sample bag's ground truth and route tokens as a bridge with ``namespace: /rover<k>``
writes them.
"""
from __future__ import annotations

import threading
from collections import Counter

import pytest
import zenoh
from rosbags.highlevel import AnyReader

from piperack.bridge.fleet import FleetMonitor
from piperack.bridge.routes import topic_to_key
from piperack.bridge.session import open_session, session_config
from piperack.bridge.tokens import QosKey, all_tokens_selector, plugin_token, route_token

from bridge_helpers import REPO, client_session, free_port, start_router, wait_for

pytestmark = pytest.mark.timeout(60)

ROUTER_CONFIG = 'config/zenoh/fleet_router_acl.json5'
ROBOT_CONFIG = str(REPO / 'config/zenoh/fleet_robot.json5')
MONITOR_CONFIG = {robot: str(REPO / f'config/zenoh/fleet_monitor_{robot}.json5') for robot in ('rover1', 'rover2')}
TOPIC, TYPE = '/plant/truth', 'std_msgs/msg/Float64MultiArray'
SAMPLES = 50   # each monitor must get this many of its robot's samples
SAMPLE_BAG = REPO / 'bags' / 'samples' / 'case2_excerpt'


@pytest.fixture
def router(processes, monkeypatch):
    monkeypatch.chdir(REPO)  # the dictionary_file is relative to the working directory
    endpoint = f'tcp/127.0.0.1:{free_port()}'
    start_router(processes, endpoint, config=ROUTER_CONFIG)
    return endpoint


class Monitor:
    """A monitoring user's session subscribed to every robot's keys and to every route token."""

    def __init__(self, endpoint: str, robot: str) -> None:
        self.session = client_session(endpoint, config_file=MONITOR_CONFIG[robot])
        self.samples: Counter[str] = Counter()
        self.tokens: set[str] = set()
        self.retired: set[str] = set()             # tokens undeclared
        self.lock = threading.Lock()
        self.subscribers = [self.session.declare_subscriber(f'{r}/**', self._on_sample) for r in MONITOR_CONFIG]
        self.subscribers.append(self.session.liveliness().declare_subscriber(
            all_tokens_selector(), self._on_token, history=True))
        self.fleet = FleetMonitor(self.session)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.samples[str(sample.key_expr)] += 1

    def _on_token(self, sample: zenoh.Sample) -> None:
        with self.lock:
            (self.tokens if sample.kind == zenoh.SampleKind.PUT else self.retired).add(str(sample.key_expr))


def test_each_monitor_reads_its_own_robot_only(router):
    robots = {r: client_session(router, config_file=ROBOT_CONFIG) for r in MONITOR_CONFIG}
    monitors: dict[str, Monitor] = {}
    try:
        keys = {r: topic_to_key(f'/{r}', TOPIC) for r in robots}
        routes = {r: route_token('MP', str(s.zid()), keys[r], TYPE, QosKey(depth=100)) for r, s in robots.items()}
        tokens = [s.liveliness().declare_token(k) for r, s in robots.items()
                  for k in (plugin_token(str(s.zid())), routes[r])]
        publishers = {r: s.declare_publisher(keys[r]) for r, s in robots.items()}
        with AnyReader([SAMPLE_BAG]) as reader:
            truth = next(bytes(raw) for c, _, raw in reader.messages() if c.topic == TOPIC)
        # Declared after the tokens: the router answers the history of each monitor's token subscription
        # with every current token it may see, at once.
        monitors = {r: Monitor(router, r) for r in robots}

        def delivered() -> bool:
            for publisher in publishers.values():
                publisher.put(truth)
            return all(m.samples[keys[r]] >= SAMPLES and routes[r] in m.tokens and r in m.fleet.records()
                       and m.fleet.records()[r].truth_count >= SAMPLES for r, m in monitors.items())
        wait_for(delivered, 30, "each monitor's own robot's samples and route token", period=0.01)
        for r, m in monitors.items():
            with m.lock:
                assert set(m.samples) == {keys[r]}, (r, m.samples)
                assert m.tokens == {routes[r]}, (r, m.tokens)
            assert set(m.fleet.records()) == {r}, (r, m.fleet.records())   # the fleet view: its robot only
        for token in tokens:    # a robot leaving: its monitor sees its route retired, the other nothing
            token.undeclare()
        wait_for(lambda: all(routes[r] in m.retired for r, m in monitors.items()), 10, 'the routes retired')
        assert all(m.retired == {routes[r]} for r, m in monitors.items())
    finally:
        for m in monitors.values():
            m.fleet.close()
            m.session.close()
        for s in robots.values():
            s.close()


def test_wrong_password_or_unknown_user_is_refused(router, tmp_path):
    for user, password in (('monitor_rover1', 'guess'), ('intruder', 'example-only-rover1-secret')):
        config_file = tmp_path / f'{user}.json5'
        config_file.write_text(f'{{transport: {{auth: {{usrpwd: {{user: "{user}", password: "{password}"}}}}}}}}')
        with pytest.raises(ValueError, match='cannot open the zenoh session'):
            open_session(session_config('client', (), (router,), config_file=str(config_file), connect_timeout=1.0))
    client_session(router, config_file=MONITOR_CONFIG['rover1']).close()  # the right password is let in
