#!/usr/bin/env python3
"""rostest of the planner's mission mode: /x_f /y_f written for each destination, a
user's destination taken next, and SIGINT mid-mission still saving the map."""
import json
import os
import signal
import subprocess
import sys
import unittest
import xmlrpc.client

import numpy as np
import rosgraph
import rospy
import rostest
from nav_msgs.msg import OccupancyGrid
from std_msgs.msg import String

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from helpers import Recorder, wait_clock, wait_for, wait_sim  # noqa: E402

from progetto_esame.common.map_io import load_map  # noqa: E402


def fake_map():
    """A 120 x 90 grid at 0.05 m: unknown, a free square, an occupied border."""
    g = OccupancyGrid()
    g.header.frame_id = 'map'
    g.info.resolution = 0.05
    g.info.width, g.info.height = 120, 90
    g.info.origin.position.x, g.info.origin.position.y = 2.0, -0.5
    g.info.origin.orientation.w = 1.0
    data = np.full((90, 120), -1, np.int8)
    data[10:80, 10:110] = 0
    data[10, 10:110] = 100
    data[10:80, 10] = 100
    data[40:45, 60:70] = 70           # occupied by map_saver's >= 65
    data[50:55, 60:70] = 40           # uncertain: unknown in the file
    g.data = data.ravel().tolist()
    return g, data


def process_ended(pid):
    """True when process ``pid`` has exited."""
    try:
        with open('/proc/%d/stat' % pid) as f:
            return f.read().split(')')[-1].split()[0] in ('Z', 'X')
    except FileNotFoundError:
        return True


class TestPlannerMissionInterrupt(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        rospy.init_node('test_planner_mission_interrupt')
        assert wait_clock(120.0), 'no /clock'
        cls.status = Recorder('/planner/status', String)
        cls.result = Recorder('/planner/result', String)
        cls.grid, cls.data = fake_map()
        cls.pub_map = rospy.Publisher('/map', OccupancyGrid, queue_size=1, latch=True)
        cls.pub_map.publish(cls.grid)

    def status_text(self):
        return self.status.last.data if self.status.last is not None else ''

    def test_1_first_destination_is_room_3(self):
        self.assertTrue(wait_for(lambda: self.status_text().startswith('goto room3'), 60.0),
                        self.status_text())
        self.assertTrue(wait_for(lambda: rospy.get_param('/x_f', None) == 11.0, 10.0))
        self.assertEqual(rospy.get_param('/y_f'), 6.0)

    def test_2_user_destination_is_explored_next(self):
        wait_sim(3.0)
        subprocess.run(['rosparam', 'set', '/x_f', '6.0'], check=True, timeout=30)
        subprocess.run(['rosparam', 'set', '/y_f', '2.2'], check=True, timeout=30)
        self.assertTrue(wait_for(lambda: 'user_area' in self.status_text()
                                 and rospy.get_param('/y_f') == 2.2, 5.0), self.status_text())
        wait_sim(3.0)
        self.assertEqual((rospy.get_param('/x_f'), rospy.get_param('/y_f')), (6.0, 2.2))

    def test_3_sigint_mid_mission_saves_the_map(self):
        master = rosgraph.Master('/test_planner_mission_interrupt')
        api = master.lookupNode('/planner')
        code, _, pid = xmlrpc.client.ServerProxy(api).getPid('/test_planner_mission_interrupt')
        self.assertEqual(code, 1)
        ros_home = os.environ.get('ROS_HOME') or os.path.expanduser('~/.ros')
        expected = os.path.join(ros_home, 'map.yaml')
        for f in (expected, expected[:-5] + '.pgm'):
            if os.path.exists(f):
                os.unlink(f)
        os.kill(pid, signal.SIGINT)
        self.assertTrue(wait_for(lambda: self.result.last is not None, 30.0), 'no result')
        r = json.loads(self.result.last.data)
        rospy.loginfo('result: %s', r)
        self.assertEqual(r['outcome'], 'interrupted')
        self.assertEqual([v['name'] for v in r['rooms_visited']], ['room3', 'user_area_1'])
        self.assertEqual(r['rooms_visited'][0]['result'], 'interrupted by the user')
        # ~map_folder is not writable: the map went to ROS_HOME, and it is valid
        self.assertEqual(r['map_path'], expected)
        m = load_map(expected)
        want = np.where(self.data < 0, -1, np.where(self.data <= 25, 0,
                                                    np.where(self.data >= 65, 100, -1)))
        self.assertTrue(np.array_equal(m.data, want))
        self.assertAlmostEqual(m.resolution, 0.05)
        self.assertEqual(m.origin, (2.0, -0.5, 0.0))
        self.assertGreater(r['sim_time'], 5.0)
        # and the process ended (gone, or a zombie roslaunch has not reaped yet)
        self.assertTrue(wait_for(lambda: process_ended(pid), 20.0))


if __name__ == '__main__':
    rostest.rosrun('progetto_esame', 'test_planner_mission_interrupt', TestPlannerMissionInterrupt)
