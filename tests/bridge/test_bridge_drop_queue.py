"""The bridge's queue towards one Zenoh lane (piperack.bridge.drop_queue)."""
from __future__ import annotations

import pytest

from piperack.bridge.drop_queue import DropQueue


def test_drop_newest_never_blocks_and_refuses_the_new_item():
    q: DropQueue[int] = DropQueue(3, 'newest')
    assert [q.put(i) for i in range(5)] == [None, None, None, 3, 4]  # the dropped item is returned
    assert q.dropped == 2 and len(q) == 3
    q.put_control('declare')
    assert q.get(0.0) == ('declare', None)  # control first, never dropped
    assert [q.get(0.0)[1] for _ in range(3)] == [0, 1, 2]
    assert q.get(0.01) == (None, None)


def test_drop_oldest_keeps_the_freshest_items():
    q: DropQueue[int] = DropQueue(3, 'oldest')
    assert [q.put(i) for i in range(6)] == [None, None, None, 0, 1, 2]
    assert q.dropped == 3 and len(q) == 3
    assert [q.get(0.0)[1] for _ in range(3)] == [3, 4, 5]


def test_every_item_is_delivered_or_returned_as_dropped():
    # the bridge's per-route invariant: taken == forwarded + dropped + still queued, whatever the policy
    for policy in ('oldest', 'newest'):
        q: DropQueue[int] = DropQueue(4, policy)
        dropped, delivered = [], []
        for i in range(20):
            victim = q.put(i)
            if victim is not None:
                dropped.append(victim)
            if i % 3 == 0:
                delivered.append(q.get(0.0)[1])
        queued = [q.get(0.0)[1] for _ in range(len(q))]
        assert sorted(dropped + delivered + queued) == list(range(20)) and q.dropped == len(dropped)


def test_bad_capacity_or_policy_is_refused():
    with pytest.raises(ValueError, match='capacity must be at least 1'):
        DropQueue(0)
    with pytest.raises(ValueError, match="policy 'latest' is not one of oldest, newest"):
        DropQueue(3, 'latest')  # type: ignore[arg-type]
