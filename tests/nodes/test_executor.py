"""The nodes' executor (piperack.nodes.executor.LeanExecutor) on a real rclpy context, in one process."""
from __future__ import annotations

import os
import threading
import time

import pytest
import rclpy
from rcl_interfaces.srv import ListParameters
from rclpy.clock import Clock, ClockType
from std_msgs.msg import Int32

from piperack.nodes.executor import LeanExecutor

pytestmark = pytest.mark.ros


@pytest.fixture
def context(monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    ctx = rclpy.Context()
    # A domain of its own (70..84: no other test's) per test process: nothing else answers these topics.
    rclpy.init(context=ctx, domain_id=70 + os.getpid() % 15)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def spin_until(executor, done, timeout=10.0):
    t_end = time.monotonic() + timeout
    while not done() and time.monotonic() < t_end:
        executor.spin_once(timeout_sec=0.05)
    return done()


def test_messages_in_order_with_message_info_and_timers(context):
    node = rclpy.create_node('lean_test', context=context)
    executor = LeanExecutor(context=context)
    executor.add_node(node)
    got, infos, ticks = [], [], []
    node.create_subscription(Int32, 'numbers', lambda m, info: (got.append(m.data), infos.append(info)), 50)
    node.create_timer(0.01, lambda: ticks.append(1), clock=Clock(clock_type=ClockType.STEADY_TIME))
    pub = node.create_publisher(Int32, 'numbers', 50)   # deep enough for the burst below
    assert spin_until(executor, lambda: pub.get_subscription_count() == 1)
    for k in range(20):
        pub.publish(Int32(data=k))
    assert spin_until(executor, lambda: len(got) == 20)
    assert got == list(range(20))
    seqs = [i['publication_sequence_number'] for i in infos]
    assert seqs == sorted(seqs) and len(set(seqs)) == 20
    assert spin_until(executor, lambda: len(ticks) >= 3)
    executor.shutdown()
    node.destroy_node()


def served_pair(context, name: str):
    """A node ``name`` spun by a LeanExecutor, and a client of its list_parameters service on a node of
    rclpy's own executor: (server node, its executor, the client, the client's executor)."""
    server = rclpy.create_node(name, context=context)
    executor = LeanExecutor(context=context)
    executor.add_node(server)
    client_node = rclpy.create_node(f'{name}_client', context=context)
    client = client_node.create_client(ListParameters, f'/{name}/list_parameters')
    client_executor = rclpy.executors.SingleThreadedExecutor(context=context)
    client_executor.add_node(client_node)
    return server, executor, client, client_executor


def slow_visit(executor: LeanExecutor) -> None:
    """One visit of the slow path (services), now."""
    executor._next_slow = 0.0
    executor.spin_once(timeout_sec=0.01)


def test_services_are_served_by_the_slow_path(context):
    _, executor, client, client_executor = served_pair(context, 'lean_server')
    assert spin_until(executor, lambda: client.service_is_ready())
    future = client.call_async(ListParameters.Request())
    t_end = time.monotonic() + 10.0
    while not future.done() and time.monotonic() < t_end:
        executor.spin_once(timeout_sec=0.02)
        client_executor.spin_once(timeout_sec=0.02)
    assert future.done() and 'use_sim_time' in future.result().result.names
    executor.shutdown()
    client_executor.shutdown()


def test_shutdown_from_another_thread_ends_spin_without_a_crash(context):
    node = rclpy.create_node('lean_spin', context=context)
    executor = LeanExecutor(context=context)
    executor.add_node(node)
    node.create_subscription(Int32, 'quiet', lambda m: None, 10)
    ended = threading.Event()

    def spin():
        try:
            executor.spin()
        except Exception:          # ShutdownException: the executor was shut down under it
            pass
        ended.set()
    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    time.sleep(0.3)
    executor.shutdown(timeout_sec=1.0)
    assert ended.wait(5.0)
    node.destroy_node()


def test_batched_reception_takes_every_sample_in_arrival_order(context):
    """Samples of two topics published alternately: the batched executor runs them in the order they
    arrived (not topic by topic), none lost, and its timers still fire."""
    node = rclpy.create_node('lean_batched', context=context)
    executor = LeanExecutor(context=context, batch_period_s=0.05)
    executor.add_node(node)
    got, ticks = [], []
    node.create_subscription(Int32, 'odd', lambda m: got.append(m.data), 100)
    node.create_subscription(Int32, 'even', lambda m: got.append(m.data), 100)
    node.create_timer(0.01, lambda: ticks.append(1), clock=Clock(clock_type=ClockType.STEADY_TIME))
    pubs = {0: node.create_publisher(Int32, 'even', 100), 1: node.create_publisher(Int32, 'odd', 100)}
    assert spin_until(executor, lambda: all(p.get_subscription_count() == 1 for p in pubs.values()))
    for k in range(60):
        pubs[k % 2].publish(Int32(data=k))
    assert spin_until(executor, lambda: len(got) == 60)
    assert got == list(range(60))
    assert spin_until(executor, lambda: len(ticks) >= 3)
    executor.shutdown()
    node.destroy_node()


def test_batch_period_must_be_positive(context):
    with pytest.raises(ValueError, match='batch_period_s'):
        LeanExecutor(context=context, batch_period_s=0.0)


def test_lazy_samples_run_before_the_sample_that_wakes_the_executor(context):
    """A lazy /clock-type subscription never wakes the executor: its samples run, in arrival order, when
    another subscription's sample wakes it (the clock published just before the state runs first), and
    without any other sample they still arrive within the drain period."""
    from rosgraph_msgs.msg import Clock as ClockMsg
    node = rclpy.create_node('lean_lazy', context=context)
    executor = LeanExecutor(context=context, lazy_types=(ClockMsg,))
    executor.add_node(node)
    got = []
    node.create_subscription(ClockMsg, 'lazy_clock', lambda m: got.append(('clock', m.clock.sec)), 100)
    node.create_subscription(Int32, 'state', lambda m: got.append(('state', m.data)), 100)
    pub_clock = node.create_publisher(ClockMsg, 'lazy_clock', 100)
    pub_state = node.create_publisher(Int32, 'state', 100)
    assert spin_until(executor, lambda: pub_clock.get_subscription_count() == 1
                      and pub_state.get_subscription_count() == 1)
    for k in range(10):
        msg = ClockMsg()
        msg.clock.sec = k
        pub_clock.publish(msg)
        pub_state.publish(Int32(data=k))
    assert spin_until(executor, lambda: len(got) == 20)
    assert got == [item for k in range(10) for item in (('clock', k), ('state', k))]
    msg = ClockMsg()
    msg.clock.sec = 99
    pub_clock.publish(msg)
    assert spin_until(executor, lambda: got[-1] == ('clock', 99))
    executor.shutdown()
    node.destroy_node()


def test_drain_takes_everything_received_without_waiting(context):
    """One drain() runs every sample already received (a witness reader of the same writer has them all:
    the writer delivers to both in the same publish), in order, with no periodic drain due."""
    node = rclpy.create_node('lean_drain', context=context)
    executor = LeanExecutor(context=context, batch_period_s=60.0)
    executor.add_node(node)
    witness_node = rclpy.create_node('lean_drain_witness', context=context)
    witness = LeanExecutor(context=context)
    witness.add_node(witness_node)
    got, seen = [], []
    node.create_subscription(Int32, 'queued', lambda m: got.append(m.data), 100)
    witness_node.create_subscription(Int32, 'queued', lambda m: seen.append(m.data), 100)
    pub = node.create_publisher(Int32, 'queued', 100)
    assert spin_until(witness, lambda: pub.get_subscription_count() == 2)
    executor.spin_once(timeout_sec=0.0)   # the drain due at start
    for k in range(30):
        pub.publish(Int32(data=k))
    assert spin_until(witness, lambda: len(seen) == 30)
    assert got == []                      # nothing runs before a drain (the period is 60 s)
    executor.drain()
    assert got == list(range(30))
    executor.shutdown()
    witness.shutdown()
    node.destroy_node()
    witness_node.destroy_node()


def test_a_request_waits_until_the_clients_reply_reader_is_known(context, monkeypatch):
    """rmw_fastrtps drops a response whose client's reply reader the server has not matched within
    100 ms (piperack.nodes.executor, module text; scripts/service_reply_race.py reproduces it across
    processes).  Here the server node's graph is made to omit the client's reply reader: the request
    must stay queued over slow-path visits, and be answered once the reader is in the graph again."""
    server, executor, client, client_executor = served_pair(context, 'delivery_server')
    assert spin_until(executor, lambda: client.service_is_ready())
    reply_topic = 'rr/delivery_server/list_parametersReply'
    assert server.get_subscriptions_info_by_topic(reply_topic, no_mangle=True)

    real = server.get_subscriptions_info_by_topic
    hidden = True

    def graph(topic, no_mangle=False):
        return [] if hidden and topic == reply_topic else real(topic, no_mangle=no_mangle)
    monkeypatch.setattr(server, 'get_subscriptions_info_by_topic', graph)

    future = client.call_async(ListParameters.Request())
    for _ in range(20):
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
