"""The bounded queue between the bridge's ROS executor and its Zenoh worker: it drops, never blocks."""
from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass, field
from typing import Generic, TypeVar

T = TypeVar('T')


@dataclass
class DropQueue(Generic[T]):
    """Bounded FIFO between the ROS executor and the Zenoh worker: ``put`` never blocks, it drops.

    ``put`` returns False (and counts a drop) when ``capacity`` items are waiting; control items
    (``put_control``) are never dropped and are served first.
    """
    capacity: int
    dropped: int = 0
    _items: deque[T] = field(default_factory=deque)
    _control: deque[object] = field(default_factory=deque)
    _cond: threading.Condition = field(default_factory=threading.Condition)

    def put(self, item: T) -> bool:
        with self._cond:
            if len(self._items) >= self.capacity:
                self.dropped += 1
                return False
            self._items.append(item)
            self._cond.notify()
            return True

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
