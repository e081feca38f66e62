"""The consumers' side of the lockstep: use another node's output by its stamp, and know
it is in.

Under the simulator's lockstep (sim/lockstep.py) every node has *published* its output
for an input stamped ``s`` before the simulation steps past ``s``; but a consumer
reads that output on its own connection, so at the consumer's input stamped ``t`` it
may not have *received* it yet, and reading "whatever came" makes the run depend on
the CPU. A :class:`StampedStream` holds one such output stream by stamp; the
consumer asks for "the newest item stamped at or before ``t - latency``" and first
waits (a condition variable, woken by each message) until the stream is known to be
complete there: an item stamped at or after that instant has arrived, or the next
one, a period later (the period from the stamps, never assumed), would be after it.

The wait never deadlocks the lockstep as long as what it waits for has already been
published: with ``latency`` at least the stream's period (plus, for camera frames, the
camera's latency), the item that completes the stream at ``t - latency`` is stamped
before ``t`` and so was published before the consumer's own input at ``t``. A
stream that does not complete within ``timeout`` wall seconds (its producer gone or
misconfigured) is reported by the caller and not waited for until its next message.

Pure Python (no rospy): stamps are integer nanoseconds of sim time.
"""
import threading
from typing import Any, Callable, List, Optional, Tuple

__all__ = ['StampedStream']


class StampedStream:
    """One input stream's last items by stamp (ns), in arrival order (stamps increase)."""

    def __init__(self, keep: int = 256) -> None:
        self.keep = int(keep)
        self.items: List[Tuple[int, Any]] = []
        self.cond = threading.Condition()
        self.received = 0
        self.gone = False           # a wait timed out: not waited for until the next item
        self._gaps: List[int] = []  # the last gaps between stamps (ns)
        self._next: Optional[int] = None   # the producer's word on the next stamp's gap

    def add(self, stamp_ns: int, item: Any, next_ns: Optional[int] = None) -> None:
        """Records ``item`` at ``stamp_ns``; a stamp going back is a restarted producer
        (the stream starts over). ``next_ns`` > 0: the producer's word that its next item
        is stamped at least that much later (known from the first item on)."""
        with self.cond:
            self._next = next_ns if next_ns is not None and next_ns > 0 else None
            if self.items and stamp_ns < self.items[-1][0]:
                self.items, self._gaps = [], []
            if self.items and stamp_ns > self.items[-1][0]:
                self._gaps = (self._gaps + [stamp_ns - self.items[-1][0]])[-8:]
            self.items.append((stamp_ns, item))
            if len(self.items) > self.keep:
                del self.items[:len(self.items) - self.keep]
            self.received += 1
            self.gone = False
            self.cond.notify_all()

    def newest_stamp(self) -> Optional[int]:
        """The newest stamp (ns), None before any item."""
        with self.cond:
            return self.items[-1][0] if self.items else None

    def period(self) -> Optional[int]:
        """The stream's period (ns): the shortest of its last gaps; None with < 2 items."""
        with self.cond:
            return min(self._gaps) if self._gaps else None

    def complete_at(self, stamp_ns: int, use_period: bool = True) -> bool:
        """True when no item stamped at or before ``stamp_ns`` can still come (with
        ``use_period`` false: only once one stamped at or after it is in)."""
        with self.cond:
            if not self.items:
                return False
            newest = self.items[-1][0]
            period = min(self._gaps) if self._gaps and use_period else None
            if self._next is not None and use_period:
                period = self._next
            return newest >= stamp_ns or (period is not None and newest + period > stamp_ns)

    def wait_complete(self, stamp_ns: int, timeout: float,
                      stop: Callable[[], bool] = lambda: False, use_period: bool = True) -> bool:
        """Waits (at most ``timeout`` wall s) until :meth:`complete_at` ``stamp_ns``;
        False on a timeout (the stream is then ``gone``: later calls return at once
        until its next item), or when ``stop()`` turns true, or while gone."""
        with self.cond:
            if self.gone:
                return self.complete_at(stamp_ns, use_period)
            self.cond.wait_for(lambda: self.complete_at(stamp_ns, use_period) or stop(), timeout)
            ok = self.complete_at(stamp_ns, use_period)
            if not ok and not stop():
                self.gone = True
            return ok

    def at(self, stamp_ns: int) -> Optional[Tuple[int, Any]]:
        """(stamp, item) of the newest item stamped at or before ``stamp_ns``; None if
        none is (kept)."""
        with self.cond:
            for item in reversed(self.items):
                if item[0] <= stamp_ns:
                    return item
            return None

    def take_until(self, stamp_ns: int) -> List[Tuple[int, Any]]:
        """Every (stamp, item) stamped at or before ``stamp_ns``, oldest first, removed
        from the stream (the newest stays as the stream's position when it is one
        of them, marked as taken: it is not returned again)."""
        with self.cond:
            out = [it for it in self.items if it[0] <= stamp_ns and it[1] is not _TAKEN]
            if out:
                keep = [it for it in self.items if it[0] > stamp_ns]
                if not keep:                       # keep the newest stamp for complete_at
                    keep = [(self.items[-1][0], _TAKEN)]
                self.items = keep
            return out


class _Taken:
    def __repr__(self) -> str:
        return '<taken>'


_TAKEN = _Taken()
