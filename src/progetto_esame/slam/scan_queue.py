"""A bounded, thread-safe queue of scans waiting for their transform or the filter.

The node's tf message filter: the subscriber's callback only puts scans here and a
worker takes them in order, so a slow tf or a slow update never blocks a callback
and no scan is lost while the queue has room. When it is full the oldest scan is
dropped (its data is the stalest) and counted, so the node can say how many.
"""
import collections
import threading
from typing import Any, Optional

__all__ = ['ScanQueue']


class ScanQueue:
    """FIFO of at most ``size`` items; put() drops the oldest when full and counts it."""

    def __init__(self, size: int) -> None:
        if int(size) < 1:
            raise ValueError('queue size must be >= 1, got %r' % (size,))
        self._items = collections.deque()
        self._size = int(size)
        self._cond = threading.Condition()
        self._closed = False
        self.put_count = 0       # items offered
        self.dropped = 0         # items dropped because the queue was full

    def __len__(self) -> int:
        with self._cond:
            return len(self._items)

    def put(self, item: Any) -> bool:
        """Queues ``item``; returns False when an older item had to be dropped for it."""
        with self._cond:
            self.put_count += 1
            ok = True
            if len(self._items) >= self._size:
                self._items.popleft()
                self.dropped += 1
                ok = False
            self._items.append(item)
            self._cond.notify_all()
            return ok

    def get(self, timeout: float) -> Optional[Any]:
        """The oldest item, waiting up to ``timeout`` s (wall) for one; None if none came
        or the queue was closed."""
        with self._cond:
            if not self._items and not self._closed:
                self._cond.wait(timeout)
            if self._closed or not self._items:
                return None
            return self._items.popleft()

    def wait_event(self, timeout: float) -> None:
        """Waits up to ``timeout`` s for a put(), a notify() or close()."""
        with self._cond:
            if not self._closed:
                self._cond.wait(timeout)

    def notify(self) -> None:
        """Wakes the waiters (e.g. a new transform arrived for the scan being held)."""
        with self._cond:
            self._cond.notify_all()

    def full(self) -> bool:
        """True when the next put() drops a scan."""
        with self._cond:
            return len(self._items) >= self._size

    def close(self) -> None:
        """Ends every wait: get() returns None from now on."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    @property
    def closed(self) -> bool:
        return self._closed
