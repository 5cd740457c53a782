"""The bounded queue between the bridge's ROS executor and one Zenoh lane: it drops by policy, never blocks."""
from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass, field
from typing import Generic, Literal, TypeVar

T = TypeVar('T')
DropPolicy = Literal['oldest', 'newest']
DROP_POLICIES: tuple[DropPolicy, ...] = ('oldest', 'newest')


@dataclass
class DropQueue(Generic[T]):
    """Bounded FIFO between the ROS executor and a Zenoh lane's thread: ``put`` never blocks, it drops.

    When ``capacity`` items are waiting, ``put`` drops one item by ``policy`` — ``'oldest'`` evicts the
    head of the queue and takes the new item (a monitor gets the freshest samples), ``'newest'`` refuses
    the new item — and returns the dropped item so that the caller can count it where it belongs.
    Control items (``put_control``) are never dropped and are served first.
    """
    capacity: int
    policy: DropPolicy = 'oldest'
    dropped: int = 0
    _items: deque[T] = field(default_factory=deque)
    _control: deque[object] = field(default_factory=deque)
    _cond: threading.Condition = field(default_factory=threading.Condition)

    def __post_init__(self) -> None:
        if self.capacity < 1:
            raise ValueError(f'DropQueue capacity must be at least 1, got {self.capacity}')
        if self.policy not in DROP_POLICIES:
            raise ValueError(f'DropQueue policy {self.policy!r} is not one of {", ".join(DROP_POLICIES)}')

    def put(self, item: T) -> T | None:
        """Enqueue ``item``; the item dropped to make room (or ``item`` itself), None if none was."""
        with self._cond:
            victim: T | None = None
            if len(self._items) >= self.capacity:
                self.dropped += 1
                if self.policy == 'newest':
                    return item
                victim = self._items.popleft()
            self._items.append(item)
            self._cond.notify()
            return victim

    def put_control(self, item: object) -> None:
        with self._cond:
            self._control.append(item)
            self._cond.notify()

    def get(self, timeout: float) -> tuple[object | None, T | None]:
        """(control item, None) or (None, data item) or (None, None) after ``timeout`` [s]."""
        with self._cond:
            if not self._control and not self._items:
                self._cond.wait(timeout)
            if self._control:
                return self._control.popleft(), None
            if self._items:
                return None, self._items.popleft()
            return None, None

    def __len__(self) -> int:
        with self._cond:
            return len(self._items)
