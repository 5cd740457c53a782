"""Telemetry client without ROS: discovery from tokens, rosbags decoding, unknown types not fatal."""
from __future__ import annotations

import io
import threading
import time

import pytest
from rosbags.typesys import Stores, get_typestore

from piperack.bridge.session import open_session, session_config
from piperack.bridge.telemetry import TelemetryClient, numeric_leaves, render_table, stream, to_plain
from piperack.bridge.tokens import QosKey, plugin_token, route_token

from bridge_helpers import client_session, free_port, wait_for

pytestmark = pytest.mark.timeout(60)

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
VECTOR3 = 'geometry_msgs/msg/Vector3'


@pytest.fixture
def fake_bridge():
    """A Zenoh peer announcing two routes in the bridge's format: one Jazzy type, one unknown type."""
    endpoint = f'tcp/127.0.0.1:{free_port()}'
    session = open_session(session_config('peer', (endpoint,)))
    zid = str(session.zid())
    qos = QosKey('reliable', 'volatile', 'keep_last', 10, TYPESTORE.hash_rihs01(VECTOR3))
    tokens = [session.liveliness().declare_token(t) for t in (
        plugin_token(zid),
        route_token('MP', zid, 'probe/force', VECTOR3, qos),
        route_token('MP', zid, 'custom/thing', 'foo_msgs/msg/Bar', QosKey()))]
    yield endpoint, session
    for token in tokens:
        token.undeclare()
    session.close()


def vector3(x: float) -> bytes:
    return bytes(TYPESTORE.serialize_cdr(TYPESTORE.types[VECTOR3](x=x, y=2.0, z=-3.5), VECTOR3))


def test_discovers_decodes_and_reports_unknown_types(fake_bridge):
    endpoint, bridge = fake_bridge
    session = client_session(endpoint)
    samples, events, lock = [], [], threading.Lock()

    def on_sample(s):
        with lock:
            samples.append(s)

    client = TelemetryClient(session, (), on_sample, events.append)
    wait_for(lambda: len(client.snapshot()) == 2, 10, 'two routes discovered')

    before = time.time()

    def received_all_three() -> bool:
        bridge.put('probe/force', vector3(1.25))
        bridge.put('custom/thing', b'\x00\x01\x00\x00')
        bridge.put('probe/force', b'\x00\x01')  # truncated CDR
        states = {s.topic: s for s in client.snapshot()}
        return bool(samples) and states['/probe/force'].errors > 0 and states['/custom/thing'].count > 0

    wait_for(received_all_three, 10, 'a decoded, an undecodable and an unknown-type sample', period=0.05)
    states = {s.topic: s for s in client.snapshot()}
    client.close()
    session.close()
    assert samples[0]['topic'] == '/probe/force' and samples[0]['type'] == VECTOR3
    assert samples[0]['msg'] == {'x': 1.25, 'y': 2.0, 'z': -3.5}
    # the publisher's stamp (its session stamps every put; read as a datetime, to the microsecond), between
    # the first put and the reception
    assert before - 1e-6 <= samples[0]['sent'] <= samples[0]['t']
    assert any('unknown type foo_msgs/msg/Bar for /custom/thing' in e for e in events)
    assert any('cannot decode /probe/force' in e for e in events)  # the truncated payload
    assert states['/custom/thing'].count > 0 and not states['/custom/thing'].decodable
    assert states['/probe/force'].errors > 0
    assert states['/probe/force'].type_hash == TYPESTORE.hash_rihs01(VECTOR3)
    table = render_table(list(states.values()), now=0.0)
    assert 'unknown type: not decoded' in table and 'x=1.25' in table


def test_topic_selection_count_and_plot_file(fake_bridge, tmp_path):
    endpoint, bridge = fake_bridge
    session = client_session(endpoint)
    stop = threading.Event()

    def publish():
        while not stop.wait(0.01):
            bridge.put('probe/force', vector3(0.5))
            bridge.put('custom/thing', b'\x00\x01\x00\x00')

    publisher = threading.Thread(target=publish)
    publisher.start()
    out = io.StringIO()
    plot = tmp_path / 'plot.png'
    try:
        rc = stream(lambda s, e: TelemetryClient(session, ('/probe/force',), s, e), 'json', 5, 20.0, out=out,
                    plot_file=str(plot))
    finally:
        stop.set()
        publisher.join()
        session.close()
    assert rc == 0
    lines = out.getvalue().splitlines()
    assert len(lines) >= 5 and all('"/probe/force"' in line for line in lines)
    assert plot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_numeric_leaves_are_in_field_order():
    plain = {'header': {'stamp': {'sec': 1}}, 'position': [1.0, 2.0], 'name': ['a'], 'ok': True}
    assert numeric_leaves(plain) == [('header.stamp.sec', 1.0), ('position[0]', 1.0), ('position[1]', 2.0)]


def test_constants_are_not_values():
    status = TYPESTORE.types['diagnostic_msgs/msg/DiagnosticStatus'](level=1, name='n', message='m',
                                                                      hardware_id='h', values=[])
    assert to_plain(status) == {'level': 1, 'name': 'n', 'message': 'm', 'hardware_id': 'h', 'values': []}
