"""Small helpers for the rostest scripts (they need a ROS master, unlike test/unit)."""
import threading
import time

import rosgraph
import rospy


class Recorder:
    """Keeps every message of a topic with its receive time in sim seconds."""

    def __init__(self, topic, msg_type, queue_size=10000, keep=True):
        self.msgs = []
        self.count = 0
        self.last = None
        self._keep = keep
        self._lock = threading.Lock()
        self.sub = rospy.Subscriber(topic, msg_type, self._cb, queue_size=queue_size)

    def _cb(self, msg):
        with self._lock:
            self.count += 1
            self.last = msg
            if self._keep:
                self.msgs.append((rospy.get_time(), msg))

    def snapshot(self):
        """A copy of the (sim time, message) list."""
        with self._lock:
            return list(self.msgs)

    def stamps(self):
        """Header stamps (s) of the messages kept."""
        return [m.header.stamp.to_sec() for _, m in self.snapshot()]

    def clear(self):
        with self._lock:
            self.msgs = []
            self.count = 0


def wait_for(predicate, timeout_wall, poll=0.05):
    """Polls ``predicate`` until true or ``timeout_wall`` wall seconds passed; returns it."""
    end = time.monotonic() + timeout_wall
    while time.monotonic() < end and not rospy.is_shutdown():
        v = predicate()
        if v:
            return v
        time.sleep(poll)
    return predicate()


def wait_sim(seconds, timeout_wall=None):
    """Sleeps ``seconds`` of simulated time (bounded by a wall-clock timeout)."""
    t_end = rospy.get_time() + seconds
    timeout_wall = timeout_wall if timeout_wall is not None else 30.0 + 20.0 * seconds
    return wait_for(lambda: rospy.get_time() >= t_end, timeout_wall)


def wait_clock(timeout_wall=60.0):
    """Waits until /clock has started (sim time > 0)."""
    return wait_for(lambda: rospy.get_time() > 0.0, timeout_wall)


def subscribed(topic, node=None):
    """True when the master lists a subscriber of ``topic`` (``node``'s, if given)."""
    _, subs, _ = rosgraph.Master(rospy.get_name()).getSystemState()
    return any(t == topic and (node is None or node in nodes) for t, nodes in subs)
