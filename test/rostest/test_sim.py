#!/usr/bin/env python3
"""rostest of sim.launch: clock, sensor rates, laser and camera truth, wheel motion."""
import math
import os
import sys
import unittest

import numpy as np
import rospy
import rostest
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, JointState, LaserScan
from std_msgs.msg import Float64, UInt32

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from helpers import Recorder, wait_clock, wait_for, wait_sim  # noqa: E402

from progetto_esame.common.world import load_world  # noqa: E402

START = (1.715, 5.5, math.pi)
LASER_X = 0.1


class TestSimBridge(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        rospy.init_node('test_sim_bridge')
        assert wait_clock(120.0), 'no /clock'
        cls.world = load_world()

    def test_1_clock_advances(self):
        t0 = rospy.get_time()
        self.assertTrue(wait_sim(1.0, 60.0))
        self.assertGreater(rospy.get_time(), t0 + 0.99)
        msg = rospy.wait_for_message('/clock', Clock, timeout=30.0)
        self.assertGreater(msg.clock.to_sec(), t0)

    def test_2_sensor_rates(self):
        """Rates in sim time, from the header stamps, within 10 % of the report's."""
        recs = {'scan': (Recorder('/my_robot/laser/scan', LaserScan), 40.0),
                'joint_states': (Recorder('/my_robot/joint_states', JointState), 1000.0),
                'camera': (Recorder('/my_robot/camera1/image_raw', Image, queue_size=50), 30.0)}
        wait_sim(1.0)                       # let the subscriptions settle
        for r, _ in recs.values():
            r.clear()
        wait_sim(4.0, 600.0)
        for name, (r, expected) in recs.items():
            st = np.array(r.stamps())
            r.sub.unregister()
            self.assertGreater(len(st), 10, name)
            rate = (len(st) - 1) / (st[-1] - st[0])
            rospy.loginfo('%s: %d messages, %.2f Hz in sim time', name, len(st), rate)
            self.assertAlmostEqual(rate / expected, 1.0, delta=0.10, msg='%s at %.2f Hz' % (name, rate))

    def test_3_scan_matches_true_walls(self):
        """Averaged over 10 scans (laser noise 0.01 m), every beam is within 2 cm of truth."""
        r = Recorder('/my_robot/laser/scan', LaserScan)
        self.assertTrue(wait_for(lambda: r.count >= 10, 120.0))
        r.sub.unregister()
        scans = [m for _, m in r.snapshot()[:10]]
        m = scans[0]
        self.assertEqual(len(m.ranges), 360)
        self.assertAlmostEqual(m.angle_min, -3.14, places=5)   # float32 fields
        self.assertAlmostEqual(m.angle_max, 3.14, places=5)
        self.assertAlmostEqual(m.range_min, 0.15, places=5)
        self.assertAlmostEqual(m.range_max, 4.0, places=5)
        self.assertEqual(m.header.frame_id, 'laser')
        ranges = np.array([s.ranges for s in scans])
        ang = m.angle_min + m.angle_increment * np.arange(360)
        x, y, yaw = START
        lx, ly = x + LASER_X * math.cos(yaw), y + LASER_X * math.sin(yaw)
        truth = self.world.raycast(lx, ly, ang + yaw, 4.0, min_range=0.15)
        hit = np.isfinite(truth)
        self.assertTrue(np.array_equal(np.isfinite(ranges).all(axis=0), hit))
        err = np.abs(ranges[:, hit].mean(axis=0) - truth[hit])
        rospy.loginfo('scan vs truth: %d beams, max error %.4f m, mean %.4f m',
                      hit.sum(), err.max(), err.mean())
        self.assertGreater(hit.sum(), 100)
        self.assertLess(err.max(), 0.02)

    def test_4_camera_sees_id1(self):
        import cv2
        from pyzbar import pyzbar
        msg = rospy.wait_for_message('/my_robot/camera1/image_raw', Image, timeout=120.0)
        self.assertEqual((msg.width, msg.height, msg.encoding), (1280, 720, 'rgb8'))
        img = np.frombuffer(msg.data, np.uint8).reshape(720, 1280, 3)
        grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
        _, binary = cv2.threshold(grey, 50, 255, cv2.THRESH_BINARY)
        found = [s.data.decode() for s in pyzbar.decode(binary)]
        self.assertEqual(found, ['id1'])

    def test_5_equal_wheel_speeds_drive_rho_omega_t(self):
        gt = Recorder('/my_robot/ground_truth', Odometry)
        left = rospy.Publisher('/my_robot/joint_left_controller/command', Float64, queue_size=1)
        right = rospy.Publisher('/my_robot/joint_right_controller/command', Float64, queue_size=1)
        wait_for(lambda: left.get_num_connections() and right.get_num_connections(), 30.0)
        omega = 2.0
        left.publish(Float64(omega))
        right.publish(Float64(omega))
        wait_sim(1.0)                       # accelerate
        t1, p1 = gt.snapshot()[-1]
        wait_sim(3.0)
        t2, p2 = gt.snapshot()[-1]
        left.publish(Float64(0.0))
        right.publish(Float64(0.0))
        dt = p2.header.stamp.to_sec() - p1.header.stamp.to_sec()
        d = math.hypot(p2.pose.pose.position.x - p1.pose.pose.position.x,
                       p2.pose.pose.position.y - p1.pose.pose.position.y)
        expected = 0.033 * omega * dt
        rospy.loginfo('drove %.4f m in %.3f s, rho omega t = %.4f m', d, dt, expected)
        self.assertAlmostEqual(d / expected, 1.0, delta=0.02)
        # straight: towards -x (yaw pi)
        self.assertLess(p2.pose.pose.position.x, p1.pose.pose.position.x)
        self.assertLess(abs(p2.pose.pose.position.y - p1.pose.pose.position.y), 0.01)

    def test_6_no_contacts(self):
        msg = rospy.wait_for_message('/my_robot/collisions', UInt32, timeout=30.0)
        self.assertEqual(msg.data, 0)


if __name__ == '__main__':
    rostest.rosrun('progetto_esame', 'test_sim_bridge', TestSimBridge)
