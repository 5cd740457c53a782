"""A bridge lane's stop (piperack.nodes.zenoh_bridge_node.Lane.close): what is queued when the bridge
stops still goes out, so a run's last samples reach the remote side (they are the last the launcher
stops the bridge after)."""
from __future__ import annotations

import threading
from collections import deque

from piperack.bridge.routes import RateLimiter
from piperack.bridge.session import open_session, session_config
from piperack.bridge.tokens import QosKey
from piperack.nodes.zenoh_bridge_node import Lane, Route


def test_a_closed_lane_puts_every_queued_sample_first():
    session = open_session(session_config('peer'))   # no listen, no connect: delivery within the session
    received: list[bytes] = []
    done = threading.Event()
    try:
        route = Route('MP', '/plant/truth', 'std_msgs/msg/Float64MultiArray', 'test/plant/truth',
                      QosKey(), RateLimiter(None))
        subscriber = session.declare_subscriber(route.key, lambda s: (received.append(bytes(s.payload)),
                                                                      len(received) == 200 and done.set()))
        lane = Lane(session, 'data', 1000, 'newest', deque())
        lane.queue.put_control(('declare', route))
        for i in range(200):                          # queued before the lane's thread runs at all
            lane.queue.put((route, i.to_bytes(4, 'little'), session.new_timestamp()))
        lane.start()
        lane.close()
        assert not lane.is_alive()
        assert done.wait(5.0), f'{len(received)} of 200 samples out'
        assert received == [i.to_bytes(4, 'little') for i in range(200)] and route.stats.forwarded == 200
        subscriber.undeclare()
    finally:
        session.close()


def test_a_lane_without_work_stops():
    session = open_session(session_config('peer'))
    try:
        lane = Lane(session, 'data', 10, 'newest', deque())
        lane.start()
        lane.close()
        assert not lane.is_alive()
    finally:
        session.close()
