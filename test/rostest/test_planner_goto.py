#!/usr/bin/env python3
"""rostest of the planner on sim + odom + control: a goal across the start room, bad
/x_f values refused, and a goal behind a wall (a local minimum) reached anyway.

Asserts on what the nodes publish: the simulator's ground truth and contact count,
the planner's commands, status and the /x_f, /y_f params.
"""
import math
import os
import subprocess
import sys
import time
import unittest

import rospy
import rostest
from nav_msgs.msg import Odometry
from std_msgs.msg import String, UInt32
from visualization_msgs.msg import Marker

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from helpers import Recorder, wait_clock, wait_for  # noqa: E402

from progetto_esame.common.robot_model import load_robot_model  # noqa: E402
from progetto_esame.msg import planner_msg  # noqa: E402

GOAL_1 = (3.3, 1.7)
GOAL_2 = (3.5, 4.3)          # behind the start room's north wall (y = 3, x 2..5)
ROBOT_RADIUS = load_robot_model().base_radius   # m (the URDF's chassis)


def rosparam_set(name, value):
    """What a user types: rosparam set NAME VALUE (the value parsed as yaml)."""
    subprocess.run(['rosparam', 'set', name, str(value)], check=True, timeout=30)


class TestPlannerGoto(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        rospy.init_node('test_planner_goto')
        assert wait_clock(120.0), 'no /clock'
        cls.gt = Recorder('/my_robot/ground_truth', Odometry)
        cls.cmd = Recorder('/my_robot/cmd_planner', planner_msg)
        cls.status = Recorder('/planner/status', String)
        cls.contacts = Recorder('/my_robot/collisions', UInt32)
        cls.force = Recorder('/planner/force', Marker)
        cls.goal = Recorder('/planner/goal', Marker)

    def last_status(self):
        return self.status.last.data if self.status.last is not None else ''

    def wait_status(self, word, sim_timeout):
        """Waits (sim time, bounded in wall time) for a status ending in ``word``."""
        t_end = rospy.get_time() + sim_timeout
        return wait_for(lambda: self.last_status().endswith(word)
                        or rospy.get_time() > t_end, 60.0 + 10.0 * sim_timeout) \
            and self.last_status().endswith(word)

    def true_xy(self):
        p = self.gt.last.pose.pose.position
        return p.x, p.y

    def min_clearance_to_path(self):
        """Closest approach of the true path to the world's solids (m)."""
        from progetto_esame.common.world import distance_to_solids, load_world
        w = load_world()
        path = [(m.pose.pose.position.x, m.pose.pose.position.y)
                for _, m in self.gt.snapshot()[::20]]
        return min(distance_to_solids(w, x, y) for x, y in path)

    def test_1_across_the_start_room(self):
        self.assertTrue(self.wait_status('reached', 150.0),
                        'goal 1 not reached, status %r' % self.last_status())
        x, y = self.true_xy()
        d = math.hypot(x - GOAL_1[0], y - GOAL_1[1])
        rospy.loginfo('goal 1: true pose (%.3f, %.3f), %.3f m from the goal', x, y, d)
        self.assertLess(d, 0.3)
        self.assertEqual(self.contacts.last.data, 0)
        self.assertGreater(self.min_clearance_to_path(), ROBOT_RADIUS + 0.1)
        self.assertEqual((rospy.get_param('/x_f'), rospy.get_param('/y_f')), GOAL_1)
        # commands at the laser rate (40 Hz of sim time) while driving
        msgs = self.cmd.snapshot()
        moving = [t for t, m in msgs if not m.stay_still]
        self.assertGreater(len(moving), 100)
        span = msgs[-1][0] - msgs[0][0]
        rate = len(msgs) / span
        rospy.loginfo('cmd_planner: %d messages in %.1f s of sim time: %.1f Hz', len(msgs), span, rate)
        self.assertGreater(rate, 30.0)
        self.assertLess(rate, 50.0)
        self.assertTrue(any(abs(m.acc_x) + abs(m.acc_y) > 1.0 for _, m in msgs))
        # rviz markers: the force arrow at the robot, pulling towards the goal on average
        arrows = [m for _, m in self.force.snapshot()]
        self.assertGreater(len(arrows), 50)
        self.assertTrue(all(m.header.frame_id == 'odom' and len(m.points) == 2 for m in arrows))
        mean = [sum(m.points[1].x - m.points[0].x for m in arrows),
                sum(m.points[1].y - m.points[0].y for m in arrows)]
        to_goal = (GOAL_1[0] - 6.2, GOAL_1[1] - 0.7)
        self.assertGreater(mean[0] * to_goal[0] + mean[1] * to_goal[1], 0.0)
        dest = [m for _, m in self.goal.snapshot() if m.id == 1][-1]
        self.assertAlmostEqual(dest.pose.position.x, GOAL_1[0])
        self.assertAlmostEqual(dest.pose.position.y, GOAL_1[1])

    def test_2_bad_destinations_are_refused(self):
        for bad in ('abc', 'nan', '30.0'):
            rosparam_set('/x_f', bad)
            t0 = time.monotonic()
            # whether it is written back, not how fast (the wall bound only ends the wait;
            # it took 0.77-0.82 s in session 25's CI); the time goes to the log
            ok = wait_for(lambda: rospy.get_param('/x_f') == GOAL_1[0], 30.0)
            rospy.loginfo('/x_f = %s written back to %.2f after %.2f s wall', bad, GOAL_1[0],
                          time.monotonic() - t0)
            self.assertTrue(ok, '/x_f = %s was not written back' % bad)
            self.assertTrue(self.last_status().endswith('reached'))

    def test_3_goal_behind_a_wall_is_reached_anyway(self):
        self.status.clear()
        t0 = time.monotonic()
        rosparam_set('/y_f', GOAL_2[1])
        rosparam_set('/x_f', GOAL_2[0])
        self.assertTrue(wait_for(lambda: 'moving' in self.last_status(), 5.0))
        rospy.loginfo('new destination noticed %.2f s (wall) after the rosparam set',
                      time.monotonic() - t0)
        self.assertTrue(self.wait_status('reached', 420.0),
                        'goal 2 not reached, status %r' % self.last_status())
        seen = [m.data for _, m in self.status.snapshot()]
        rospy.loginfo('statuses: %s', seen)
        self.assertIn('goto - escaping', seen)       # it was held in a local minimum
        x, y = self.true_xy()
        d = math.hypot(x - GOAL_2[0], y - GOAL_2[1])
        rospy.loginfo('goal 2: true pose (%.3f, %.3f), %.3f m from the goal', x, y, d)
        self.assertLess(d, 0.6)
        self.assertGreater(y, 3.2)                   # on the far side of the wall
        self.assertEqual(self.contacts.last.data, 0)
        self.assertGreater(self.min_clearance_to_path(), ROBOT_RADIUS + 0.1)
        self.assertEqual((rospy.get_param('/x_f'), rospy.get_param('/y_f')), GOAL_2)


if __name__ == '__main__':
    rostest.rosrun('progetto_esame', 'test_planner_goto', TestPlannerGoto)
