"""What the planner takes from the SLAM, and when: a fixed sim-time latency after the
SLAM's stamps (``~slam_latency``), so that under the simulator's lockstep the planner
knows the same map at the same scan on any machine, however late a message arrives."""
from typing import Any, List, Optional, Tuple

__all__ = ['PoseHistory']


class PoseHistory:
    """The last odometry poses by stamp, so a scan is planned with the pose at its own
    stamp (the newest at or before it), not whichever arrived last: under the
    lockstep, the same pose at the same scan on any machine."""

    def __init__(self, keep: int = 64) -> None:
        self.keep = int(keep)
        self.items: List[Tuple[float, Any]] = []

    def add(self, stamp: float, pose: Any) -> None:
        """Records ``pose`` at ``stamp`` (s); an older stamp than the newest is ignored."""
        if self.items and stamp < self.items[-1][0]:
            return
        self.items.append((stamp, pose))
        if len(self.items) > self.keep:
            del self.items[:len(self.items) - self.keep]

    def newest_stamp(self) -> Optional[float]:
        """The newest stamp recorded, None before any."""
        return self.items[-1][0] if self.items else None

    def period(self) -> Optional[float]:
        """The odometry's period (s) from its stamps: the shortest gap of the last few;
        None with fewer than two."""
        last = self.items[-8:]
        gaps = [b[0] - a[0] for a, b in zip(last[:-1], last[1:]) if b[0] > a[0]]
        return min(gaps) if gaps else None

    def complete_at(self, stamp: float) -> bool:
        """True when no pose at or before ``stamp`` can still come: the next one, a
        period after the newest, would be later (the rate from the stamps, not assumed)."""
        newest, period = self.newest_stamp(), self.period()
        if newest is None:
            return False
        return newest >= stamp - 1e-9 or (period is not None and newest + period > stamp + 1e-9)

    def at(self, stamp: float) -> Optional[Tuple[float, Any]]:
        """(stamp, pose) of the newest pose at or before ``stamp``; the oldest kept when
        all are later; None when empty."""
        if not self.items:
            return None
        for item in reversed(self.items):
            if item[0] <= stamp:
                return item
        return self.items[0]
