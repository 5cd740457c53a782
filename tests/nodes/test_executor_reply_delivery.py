"""LeanExecutor takes a service request only once this participant knows the client's reply reader.

rmw_fastrtps drops a response whose client's reply reader the server has not matched within 100 ms
(piperack.nodes.executor, module text; scripts/service_reply_race.py reproduces it across processes by
dropping that reader's discovery datagram).  Here server and client share one participant, and the
server node's graph is made to omit the client's reply reader: the request must stay queued over
slow-path visits, and be answered once the reader is in the graph again.
"""
from __future__ import annotations

import time

import pytest
import rclpy
from rcl_interfaces.srv import ListParameters

from piperack.nodes.executor import LeanExecutor

pytestmark = pytest.mark.ros

VISITS = 20


@pytest.fixture
def context(monkeypatch):
    # No discovery beyond this process: the test's own endpoints match each other, nothing else joins.
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'OFF')
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=105)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def slow_visit(executor: LeanExecutor) -> None:
    """One visit of the slow path (services), now."""
    executor._next_slow = 0.0
    executor.spin_once(timeout_sec=0.01)


def test_a_request_waits_until_the_clients_reply_reader_is_known(context, monkeypatch):
    server = rclpy.create_node('delivery_server', context=context)
    executor = LeanExecutor(context=context)
    executor.add_node(server)
    client_node = rclpy.create_node('delivery_client', context=context)
    client = client_node.create_client(ListParameters, '/delivery_server/list_parameters')
    client_executor = rclpy.executors.SingleThreadedExecutor(context=context)
    client_executor.add_node(client_node)
    assert client.wait_for_service(timeout_sec=10.0)
    reply_topic = 'rr/delivery_server/list_parametersReply'
    assert server.get_subscriptions_info_by_topic(reply_topic, no_mangle=True)

    real = server.get_subscriptions_info_by_topic
    hidden = True

    def graph(topic, no_mangle=False):
        return [] if hidden and topic == reply_topic else real(topic, no_mangle=no_mangle)
    monkeypatch.setattr(server, 'get_subscriptions_info_by_topic', graph)

    future = client.call_async(ListParameters.Request())
    for _ in range(VISITS):
        slow_visit(executor)
        client_executor.spin_once(timeout_sec=0.01)
    assert not future.done(), 'a request was taken while its reply reader was unknown: its answer would be lost'

    hidden = False
    deadline = time.monotonic() + 60.0   # a bound for a loaded machine, not a timing claim
    while not future.done() and time.monotonic() < deadline:
        slow_visit(executor)
        client_executor.spin_once(timeout_sec=0.05)
    assert future.done() and 'use_sim_time' in future.result().result.names
    executor.shutdown()
    client_executor.shutdown()
