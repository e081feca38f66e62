"""What several nodes share: the parameter reader (the one policy for a bad value), the
lockstep answer, and the world file named by their ``~world`` param."""
from typing import Type, TypeVar

import rospy
from std_msgs.msg import Time

from progetto_esame.common.params import MISSING, ParamError, fill_params
from progetto_esame.common.world import WorldFileError, default_world_path, load_world

T = TypeVar('T')


def private_lookup(name: str):
    """``~name`` from the parameter server, MISSING when it is not set."""
    key = '~' + name
    return rospy.get_param(key) if rospy.has_param(key) else MISSING


def read_params(cls: Type[T], node: str) -> T:
    """The node's parameter dataclass filled from its private parameters; a bad value
    is a fatal log line naming the parameter, its value and the allowed range, and exit."""
    try:
        return fill_params(cls, private_lookup)
    except ParamError as e:
        rospy.logfatal('%s: bad parameter: %s', node, e)
        raise SystemExit(1)


def world_from_param(node):
    """The world of the ``~world`` param (default the package's config/world.yaml) and
    its path; a missing or malformed file is a fatal log line naming it, and exit."""
    path = rospy.get_param('~world', default_world_path())
    try:
        return load_world(path), path
    except WorldFileError as e:
        rospy.logfatal('%s: %s', node, e)
        raise SystemExit(1)


class LockstepAnswer:
    """A node's word to the simulator bridge's lockstep: ``~lockstep`` (std_msgs/Time)
    carries the sim stamp of the newest input the node has completely answered (its
    outputs for it published). The bridge holds the simulation until every node it
    waits for has answered up to the stamp it depends on (docs/interfaces.md)."""

    def __init__(self) -> None:
        self._pub = rospy.Publisher('~lockstep', Time, queue_size=20)
        self._last = None

    def answer(self, stamp: rospy.Time) -> None:
        """Tell the bridge every input stamped up to ``stamp`` has been answered."""
        if self._last is not None and stamp <= self._last:
            return
        self._last = stamp
        try:
            self._pub.publish(Time(data=stamp))
        except rospy.ROSException:
            pass                        # shutting down: nobody waits any more
