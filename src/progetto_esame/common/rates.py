"""One rate limiter on message stamps (sim time), for every node that decimates.

The simulator bridge fires its sensors at fixed rates of simulated time and the
odometry publishes its 1 kHz integration at 100 Hz: both are "the first stamp of
each period slot", with stamps in integer nanoseconds so that rates are exact and
no float drift accumulates over a mission (a 30 Hz period is not a whole number of
1 ms steps: slot k fires on the first stamp >= k * period, as a clock would).
"""
from typing import Any, List, Optional, Tuple

__all__ = ['RateLimiter', 'period_ns', 'pending_due']


def period_ns(rate_hz: float, zero: str = 'never') -> Optional[int]:
    """The period (ns) of a rate in Hz: ``None`` = never fires, ``0`` = every stamp.

    ``zero`` says what a rate of 0 means: ``'never'`` (the simulator's sensors: off)
    or ``'every'`` (the odometry: publish every reading); a negative rate is never.
    """
    if zero not in ('never', 'every'):
        raise ValueError("zero must be 'never' or 'every', got %r" % (zero,))
    if rate_hz != rate_hz or rate_hz < 0:      # NaN or negative
        return None
    if rate_hz == 0:
        return 0 if zero == 'every' else None
    return max(1, int(round(1e9 / rate_hz)))


class RateLimiter:
    """True once per period of the stamps, on the first stamp of each period slot.

    Stamps are integer nanoseconds of sim time and are expected to increase; a stamp
    back in an earlier slot (a clock reset) starts over from it. Missed slots (a
    pause) are skipped, not caught up.
    """

    def __init__(self, period: Optional[int]) -> None:
        self.period = period       # ns; None = never, 0 = every stamp
        self.slot: Optional[int] = None

    @classmethod
    def from_hz(cls, rate_hz: float, zero: str = 'never') -> 'RateLimiter':
        """A limiter for a rate in Hz (see :func:`period_ns` for 0 and negatives)."""
        return cls(period_ns(rate_hz, zero))

    @property
    def rate_hz(self) -> float:
        """The rate (Hz) it fires at; 0 for never, inf for every stamp."""
        if self.period is None:
            return 0.0
        return float('inf') if self.period == 0 else 1e9 / self.period

    def due(self, stamp_ns: int) -> bool:
        """Whether ``stamp_ns`` is the first stamp of a new period slot."""
        if self.period is None:
            return False
        if self.period == 0:
            return True
        slot = stamp_ns // self.period
        if slot == self.slot:
            return False
        self.slot = slot
        return True


def pending_due(pending: List[Tuple[float, Any]], t_now: float,
                latency: float) -> Optional[Tuple[float, Any]]:
    """The newest (stamp, item) of ``pending`` stamped at least ``latency`` s before
    ``t_now``, removed from the list with every older one; None when none is due yet.
    Items due later stay, in their order."""
    due = None
    keep = []
    for stamp, item in pending:
        if stamp <= t_now - latency:
            if due is None or stamp >= due[0]:
                due = (stamp, item)
        else:
            keep.append((stamp, item))
    pending[:] = keep
    return due
