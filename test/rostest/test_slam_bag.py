#!/usr/bin/env python3
"""rostest of slam_gmapping fed by ``rosbag play --clock`` (slam_bag.test).

Writes a bag of a synthetic drive in the report's world (progetto_esame.slam.synthetic:
exact scans with 1 cm noise, odometry 2 % long, turns 4 % wide, 0.03 rad/m of drift)
with /scan, /tf (odom -> base_link) and a latched /tf_static (base_link -> laser),
plays it at 4x, and checks what the node published: /map against the world's true
occupancy, the SLAM pose (tf map -> base_link) against the truth, a refused scan of
the wrong size in the bag.
"""
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
import unittest

import numpy as np
import rosbag
import rospy
import rostest
import tf2_ros
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import OccupancyGrid
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import LaserScan
from tf2_msgs.msg import TFMessage

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from helpers import Recorder, subscribed, wait_for  # noqa: E402

from progetto_esame.common.world import load_world  # noqa: E402
from progetto_esame.evaluation.scoring import map_agreement, pose_error  # noqa: E402
from progetto_esame.slam import synthetic  # noqa: E402

ROUTE = [(6.2, 3.4), (8.5, 4.2), (9.0, 5.2), (11.5, 5.4)]   # start room to room 3
DT = 0.05                                                   # 20 Hz scans


def transform(parent, child, stamp, x, y, yaw, z=0.0):
    t = TransformStamped()
    t.header.stamp = stamp
    t.header.frame_id, t.child_frame_id = parent, child
    t.transform.translation.x, t.transform.translation.y = x, y
    t.transform.translation.z = z
    t.transform.rotation.z, t.transform.rotation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return t


def scan_msg(stamp, ranges, n=360, a0=-3.14, a1=3.14):
    m = LaserScan()
    m.header.stamp, m.header.frame_id = stamp, 'laser'
    m.angle_min, m.angle_max = a0, a1
    m.angle_increment = (a1 - a0) / (n - 1)
    m.range_min, m.range_max = synthetic.RANGE_MIN, synthetic.RANGE_MAX
    m.ranges = [float(r) for r in ranges]
    return m


def write_bag(path, world):
    """The drive as a bag; returns the truth and odometry at each scan stamp."""
    truth, odom, stamps = [], [], []
    with rosbag.Bag(path, 'w') as bag:
        t0 = rospy.Time(1.0)
        bag.write('/tf_static', TFMessage([transform('base_link', 'laser', t0, synthetic.LASER_X,
                                                     0.0, 0.0, 0.15)]), t0,
                  connection_header={'topic': '/tf_static', 'type': TFMessage._type,
                                     'md5sum': TFMessage._md5sum,
                                     'message_definition': TFMessage._full_text,
                                     'latching': '1', 'callerid': '/robot_state_publisher'})
        for i, (t, tp, op, ranges) in enumerate(synthetic.drive(
                world, ROUTE, scale=(0.02, 0.04), drift=0.03, dt=DT, seed=4)):
            st = t0 + rospy.Duration(t + DT)
            bag.write('/tf', TFMessage([transform('odom', 'base_link', st, *op)]), st)
            bag.write('/scan', scan_msg(st, ranges), st)
            if i % 25 == 10:   # now and then a stray scan of another laser: refused
                # (the node keeps only the newest scan while it integrates one, and the
                # bag plays at 4x: a lone stray scan is often dropped unseen)
                for k in (1, 2, 3):
                    half = st + rospy.Duration(DT * k / 4)
                    bag.write('/scan', scan_msg(half, np.ones(100), 100, -1.0, 1.0), half)
            truth.append(tp)
            odom.append(op)
            stamps.append(st.to_sec())
    return np.array(stamps), np.array(truth), np.array(odom)


class TestSlamBag(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        rospy.init_node('test_slam_bag')
        cls.world = load_world()
        cls.dir = tempfile.mkdtemp(prefix='test_slam_bag_')
        bag = os.path.join(cls.dir, 'drive.bag')
        cls.stamps, cls.truth, cls.odom = write_bag(bag, cls.world)
        cls.tf = tf2_ros.Buffer(rospy.Duration(600.0))
        cls.listener = tf2_ros.TransformListener(cls.tf)
        cls.maps = Recorder('/map', OccupancyGrid, queue_size=5)
        cls.log = Recorder('/rosout', Log, queue_size=1000)
        assert wait_for(lambda: subscribed('/scan', '/slam_gmapping'), 60.0), \
            'slam_gmapping never subscribed to /scan'
        t0 = time.monotonic()
        cls.play = subprocess.run(['rosbag', 'play', '--clock', '-q', '-r', '4', '-d', '1', bag],
                                  capture_output=True, text=True, timeout=240)
        cls.play_wall = time.monotonic() - t0
        wait_for(lambda: cls.maps.count and cls.maps.last.header.stamp.to_sec()
                 > cls.stamps[-1] - 3.0, 20.0)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir, ignore_errors=True)

    def test_1_bag_played(self):
        self.assertEqual(self.play.returncode, 0, self.play.stderr)
        rospy.loginfo('test_slam_bag: %.1f s of drive played in %.1f s',
                      self.stamps[-1] - self.stamps[0], self.play_wall)

    def test_4_stray_scans_refused_with_a_warning(self):
        refused = [m.msg for _, m in self.log.snapshot()
                   if m.name == '/slam_gmapping' and m.level == Log.WARN
                   and 'scan refused: 100 beams' in m.msg]
        self.assertTrue(refused)

    def test_2_map_agrees_with_the_world(self):
        self.assertGreater(self.maps.count, 5)
        m = self.maps.last
        self.assertEqual(m.header.frame_id, 'map')
        data = np.array(m.data, np.int8).reshape(m.info.height, m.info.width)
        # recall over the true walls in view of the drive's true path (evaluation/scoring.py)
        a = map_agreement(data, m.info.resolution,
                          (m.info.origin.position.x, m.info.origin.position.y), self.world,
                          np.asarray(self.truth)[:, :2])
        rospy.loginfo('test_slam_bag: map vs the true world: %s', a)
        self.assertGreater(a.known, 20000)
        self.assertGreaterEqual(a.precision, 0.85)
        self.assertGreaterEqual(a.recall, 0.85)

    def test_3_slam_pose_beats_the_odometry(self):
        t = rospy.Time.from_sec(self.stamps[-1])
        tr = self.tf.lookup_transform('map', 'base_link', t, rospy.Duration(5.0))
        q = tr.transform.rotation
        slam = np.array([tr.transform.translation.x, tr.transform.translation.y,
                         math.atan2(2 * q.w * q.z, 1 - 2 * q.z * q.z)])
        e_slam, h_slam = pose_error(slam, self.truth[-1])
        e_odom, _ = pose_error(self.odom[-1], self.truth[-1])
        rospy.loginfo('test_slam_bag: final position error SLAM %.3f m (%.2f deg), odometry '
                      '%.3f m', e_slam, math.degrees(h_slam), e_odom)
        self.assertGreater(e_odom, 0.4)
        self.assertLess(e_slam, 0.15)
        self.assertLess(math.degrees(h_slam), 3.0)


if __name__ == '__main__':
    rostest.rosrun('progetto_esame', 'test_slam_bag', TestSlamBag)
