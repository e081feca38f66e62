"""The user's destination in the global params /x_f, /y_f: when a new value counts (no ROS).

A user sets ``/x_f`` then ``/y_f`` (two ``rosparam set`` calls): a pair that differs from
what the planner wrote last is taken once it has stood still for ``settle`` seconds
(wall time: the user is outside the simulation), so the half-set pair in between is
never acted on. :class:`GoalInput` is that state machine; the node polls the params and
feeds them to :meth:`GoalInput.update`, and tells it what it writes itself
(:meth:`GoalInput.wrote`).
"""
import time
from typing import Any, Callable, Optional, Tuple

__all__ = ['GoalInput']


class GoalInput:
    """Settle-and-accept of the /x_f, /y_f pair."""

    def __init__(self, settle: float = 0.7, clock: Callable[[], float] = time.monotonic):
        self.settle = float(settle)
        self.clock = clock
        self.written: Optional[Tuple[float, float]] = None   # what the planner wrote last
        self._seen = None
        self._since = 0.0

    def wrote(self, xy: Optional[Tuple[float, float]]) -> None:
        """The planner wrote ``xy`` to /x_f, /y_f (None: forget, so it is written again)."""
        self.written = None if xy is None else (float(xy[0]), float(xy[1]))
        self._seen = None

    def update(self, x: Any, y: Any) -> Optional[Tuple[Any, Any]]:
        """The params' current values; returns the pair to act on once it settled, else None.

        Nothing is taken before the planner wrote a destination (the mission has not
        started), nor while the values equal what it wrote."""
        if self.written is None:
            return None
        now = (x, y)
        try:
            if (float(x), float(y)) == self.written:
                self._seen = None
                return None
        except (TypeError, ValueError):
            pass                         # not numbers: the mission refuses them with the reason
        if now != self._seen:            # changed: wait until it stands still
            self._seen, self._since = now, self.clock()
            return None
        if self.clock() - self._since < self.settle:
            return None
        self._seen = None
        return now
