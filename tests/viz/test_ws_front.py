"""The WebSocket front lets a client asking for the protocol's former name (``foxglove.websocket.v1``)
talk to the Foxglove SDK's server, which accepts only ``foxglove.sdk.v1``: the SDK's real server and a
client written against the published protocol (piperack.viz.ws_client), in one process, no ROS."""
from __future__ import annotations

import errno
import socket
import time

import foxglove
import pytest
from tornado.httpclient import HTTPClientError

from piperack.viz import ws_front
from piperack.viz.ws_client import FoxgloveWsClient

REQUEST = (b'GET / HTTP/1.1\r\nHost: localhost:8765\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n'
           b'Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n')


def request(*protocol_lines: bytes) -> bytes:
    return REQUEST + b''.join(b'Sec-WebSocket-Protocol: ' + line + b'\r\n' for line in protocol_lines) + b'\r\n'


def test_only_a_request_for_the_former_name_alone_is_renamed():
    assert ws_front.needs_rename(request(b'foxglove.websocket.v1'))
    assert ws_front.needs_rename(request(b'other, foxglove.websocket.v1'))
    assert not ws_front.needs_rename(request(b'foxglove.websocket.v1, foxglove.sdk.v1'))  # the Foxglove app
    assert not ws_front.needs_rename(request(b'foxglove.websocket.v1', b'foxglove.sdk.v1'))
    assert not ws_front.needs_rename(request(b'other'))
    assert not ws_front.needs_rename(request())


def test_the_renamed_request_and_answer_name_one_subprotocol_and_keep_every_other_line():
    renamed = ws_front.request_for_sdk(request(b'other, foxglove.websocket.v1'))
    assert ws_front.offered_subprotocols(renamed) == ['foxglove.sdk.v1']
    assert set(renamed.split(b'\r\n')) - set(REQUEST.split(b'\r\n')) == {b'Sec-WebSocket-Protocol: foxglove.sdk.v1'}
    assert renamed.endswith(b'\r\n\r\n')
    answer = (b'HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\n'
              b'sec-websocket-protocol: foxglove.sdk.v1\r\n\r\n')
    assert ws_front.offered_subprotocols(ws_front.answer_for_client(answer)) == ['foxglove.websocket.v1']
    refusal = b'HTTP/1.1 400 Bad Request\r\ncontent-length: 3\r\n\r\n'
    assert ws_front.answer_for_client(refusal) == refusal


@pytest.fixture
def served():
    """(the SDK's server with one channel logging a message every 10 ms, the front before it)."""
    context = foxglove.Context()
    server = foxglove.start_server(name='front-test', host='127.0.0.1', port=0, context=context, capabilities=[])
    channel = foxglove.Channel('/numbers', message_encoding='json', context=context,
                               schema=foxglove.Schema(name='n', encoding='jsonschema', data=b'{"type": "object"}'))
    front = ws_front.WebSocketFront('127.0.0.1', 0, server.port)
    try:
        yield server, front, channel
    finally:
        front.stop()
        server.stop()


def watch(port: int, channel: foxglove.Channel, subprotocols: list[str]) -> FoxgloveWsClient:
    """A client on ``port`` asking for ``subprotocols``, once it got messages of ``/numbers`` or ended."""
    client = FoxgloveWsClient(port, subprotocols=subprotocols)
    client.start()
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and client.is_alive() and len(client.received) < 3:
        channel.log(b'{"n": 1}')
        time.sleep(0.01)
    client.stop.set()
    client.join(timeout=10)
    return client


@pytest.mark.parametrize('subprotocols', [['foxglove.websocket.v1'], ['foxglove.sdk.v1'],
                                          ['foxglove.sdk.v1', 'foxglove.websocket.v1']])
def test_a_client_of_either_name_gets_the_servers_messages_through_the_front(served, subprotocols):
    _, front, channel = served
    client = watch(front.port, channel, subprotocols)
    assert client.error is None, repr(client.error)
    assert client.subprotocol == subprotocols[0]
    assert client.server_info['name'] == 'front-test'
    assert len(client.received) >= 3 and client.received[0].channel['topic'] == '/numbers'
    assert client.received[0].payload == b'{"n": 1}'


def test_the_sdk_alone_refuses_the_former_name_and_the_front_passes_its_refusal_of_others(served):
    """Why the front exists (should the SDK accept the former name one day, this fails and the front can go)."""
    server, front, channel = served
    for port, subprotocols in ((server.port, ['foxglove.websocket.v1']), (front.port, ['other'])):
        client = watch(port, channel, subprotocols)
        assert isinstance(client.error, HTTPClientError) and client.error.code == 400, repr(client.error)


def test_a_port_in_use_is_refused_at_construction():
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        with pytest.raises(OSError) as refused:
            ws_front.WebSocketFront('127.0.0.1', taken.getsockname()[1], 1)
    assert refused.value.errno == errno.EADDRINUSE


def test_stop_closes_the_clients_connections(served):
    _, front, channel = served
    client = FoxgloveWsClient(front.port, subprotocols=['foxglove.websocket.v1'])
    client.start()
    assert client.subscribed.wait(20)
    front.stop()
    client.join(timeout=10)
    assert not client.is_alive()


def server_frame(opcode: int, payload: bytes) -> bytes:
    return ws_front._frame(0x80 | opcode, payload)


REFUSAL = b'{"op":"status","level":2,"message":"Server does not support parameters capability"}'
OURS = {'Server does not support parameters capability': 'restart with --allow-parameters'}


def test_the_rewriter_replaces_a_mapped_status_and_passes_every_other_frame_as_it_came():
    other = server_frame(1, b'{"op":"status","level":2,"message":"other"}')
    binary = server_frame(2, bytes(70_000))   # a 64-bit length
    advertise = server_frame(1, b'{"op":"advertise","channels":[]}' + b' ' * 300)   # a 16-bit length
    stream = other + binary + server_frame(1, REFUSAL) + advertise
    for chunk in (1, 7, 1 << 16, len(stream)):   # however TCP cuts it
        rewriter = ws_front.StatusRewriter(OURS)
        out = b''.join(rewriter.feed(stream[i:i + chunk]) for i in range(0, len(stream), chunk))
        expected = server_frame(1, b'{"op":"status","level":2,"message":"restart with --allow-parameters"}')
        assert out == other + binary + expected + advertise, chunk


def test_the_front_says_the_sdks_refusal_in_its_own_words():
    context = foxglove.Context()
    server = foxglove.start_server(name='front-test', host='127.0.0.1', port=0, context=context, capabilities=[])
    front = ws_front.WebSocketFront('127.0.0.1', 0, server.port, refusals=OURS)
    try:
        for subprotocols in (['foxglove.sdk.v1'], ['foxglove.websocket.v1']):
            client = FoxgloveWsClient(front.port, subprotocols=subprotocols)
            client.start()
            client.send({'op': 'getParameters', 'parameterNames': [], 'id': 'a'})
            status = client.answer(lambda a: a['op'] == 'status', 20)
            client.stop.set()
            client.join(timeout=10)
            assert status == {'op': 'status', 'level': 2, 'message': 'restart with --allow-parameters'}, client.error
    finally:
        front.stop()
        server.stop()
