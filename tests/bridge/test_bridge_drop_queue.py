"""The bridge's queue towards Zenoh (piperack.bridge.drop_queue)."""
from __future__ import annotations

from piperack.bridge.drop_queue import DropQueue


def test_drop_queue_never_blocks_and_counts():
    q: DropQueue[int] = DropQueue(3)
    assert [q.put(i) for i in range(5)] == [True, True, True, False, False]
    assert q.dropped == 2 and len(q) == 3
    q.put_control('declare')
    assert q.get(0.0) == ('declare', None)  # control first, never dropped
    assert [q.get(0.0)[1] for _ in range(3)] == [0, 1, 2]
    assert q.get(0.01) == (None, None)
