#!/usr/bin/env python3
"""rostest: slam_gmapping on test_turtlebot.bag as shipped, live (slam_turtlebot.test).

Plays the bag with ``rosbag play --clock`` and checks that a map is published, that
the node integrated as many scans as C++ slam_gmapping does on it (25 with gmapping's
defaults, the first included), that
it warned about the bag's recorded map -> odom and about none of its scans being
dropped, and that nothing was logged at ERROR.
"""
import os
import subprocess
import sys
import unittest

import rospy
import rostest
from nav_msgs.msg import OccupancyGrid
from rosgraph_msgs.msg import Log
from std_msgs.msg import Float64

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from helpers import Recorder, wait_for  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.environ.get('SLAM_DATA', os.path.join(HERE, '..', '..', '..', '..', 'shared', 'data',
                                                'slam'))
BAG = next((p for p in (os.path.join(DATA, 'test_turtlebot.bag'),
                        '/work/shared/data/slam/test_turtlebot.bag') if os.path.exists(p)), None)


@unittest.skipIf(BAG is None, 'test_turtlebot.bag not found (set SLAM_DATA)')
class TestSlamTurtlebot(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        rospy.init_node('test_slam_turtlebot')
        cls.maps = Recorder('/map', OccupancyGrid, queue_size=5)
        cls.log = Recorder('/rosout', Log, queue_size=2000)
        # ~entropy: one message per integrated scan (the first included)
        cls.entropy = Recorder('/slam_gmapping/entropy', Float64, queue_size=1000)
        # the node is up when it subscribes to /scan: wait for that, not a fixed time
        wait_for(lambda: _subscribed('/scan'), 60.0)
        cls.play = subprocess.run(['rosbag', 'play', '--clock', '-q', BAG],
                                  capture_output=True, text=True, timeout=200)
        # the bag's clock stops with it: the last scans are being integrated
        last = [-1]

        def settled():
            n = cls.entropy.count
            done = n == last[0]
            last[0] = n
            return done and n > 0
        wait_for(lambda: settled() or cls.entropy.count >= 25, 60.0, poll=2.0)

    def test_a_map_with_the_updates_cpp_makes(self):
        self.assertEqual(self.play.returncode, 0, self.play.stderr[-500:])
        # 25 integrated (the first included) at -r 1 and -r 5 on a loaded machine;
        # C++ slam_gmapping makes 25 updates (../shared/data/slam/README.md)
        self.assertEqual(self.entropy.count, 25)
        self.assertGreater(self.maps.count, 0)
        m = self.maps.last
        known = sum(1 for v in m.data if v >= 0)
        self.assertGreater(known, 5000)                        # a 4 x 4 m room at least
        self.assertGreater(sum(1 for v in m.data if v == 100), 200)
        # the map covers the area seen, not gmapping's +-100 m
        self.assertLess(m.info.width * m.info.height, 1000 * 1000)

    def test_every_scan_reached_the_filter_and_the_foreign_map_odom_was_named(self):
        logs = [r for _, r in self.log.snapshot()]
        texts = [r.msg for r in logs if r.name == '/slam_gmapping']
        self.assertTrue(any('also publishes map -> odom' in t for t in texts), texts[:5])
        self.assertFalse(any('scans dropped' in t for t in texts))
        self.assertFalse([r.msg for r in logs if r.level >= Log.ERROR])


def _subscribed(topic):
    import rosgraph
    try:
        _, subs, _ = rosgraph.Master('/test').getSystemState()
    except Exception:
        return False
    return any(t == topic and '/slam_gmapping' in nodes for t, nodes in subs)


if __name__ == '__main__':
    rostest.rosrun('progetto_esame', 'test_slam_turtlebot', TestSlamTurtlebot)
