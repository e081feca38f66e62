"""What the planner takes from the SLAM, and when: a fixed sim-time latency after the
SLAM's stamps (``~slam_latency``), so that under the simulator's lockstep the planner
knows the same map at the same scan on any machine, however late a message arrives."""
from typing import Any, List, Optional, Tuple

__all__ = ['pending_due']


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
