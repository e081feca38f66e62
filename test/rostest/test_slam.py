#!/usr/bin/env python3
"""rostest of slam_gmapping on the simulator with wheel-slip noise (slam.test).

The test drives the robot itself, with wheel speed commands, from the start pose out
of the start room, across the corridor and into room 3, then spins it once on the
spot. It steers on the ground truth (a test harness may; no node does), along
waypoints checked against the true world to stay clear of every wall, so the route
is the same whatever the noise. The bridge's slip noise corrupts the encoders only,
so the raw odometry drifts while the robot drives the same path. Asserted on what the nodes
published: the SLAM pose (tf map -> base_link) stays closer to /my_robot/ground_truth than the raw odometry,
/map agrees with the world's true occupancy (precision and recall >= 0.85 over the
area seen, progetto_esame.evaluation.scoring), map -> odom comes at the configured period
and future-dated, ~entropy is published, bad scans are refused without harm.
"""
import math
import os
import sys
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
from nav_msgs.msg import MapMetaData, OccupancyGrid, Odometry
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Float64, UInt32
from tf2_msgs.msg import TFMessage

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from helpers import Recorder, wait_clock, wait_for, wait_sim  # noqa: E402

from progetto_esame.common.geometry import yaw_from_quaternion  # noqa: E402
from progetto_esame.common.robot_model import load_robot_model  # noqa: E402
from progetto_esame.common.world import load_world  # noqa: E402
from progetto_esame.evaluation.scoring import interpolate_poses, map_agreement, pose_error  # noqa: E402
from progetto_esame.slam.synthetic import RouteFollower  # noqa: E402

START = (5.5, 1.5, math.pi / 2)
WAYPOINTS = [(6.2, 3.5), (8.6, 4.6), (10.9, 5.3)]  # out of the start room, into room 3
RHO, D = 0.033, 0.24                                # wheel radius, separation (m)
ROBOT_RADIUS = load_robot_model().base_radius   # m (the URDF's chassis)
V, W_MAX = 0.2, 0.6                                 # m/s, rad/s



def clearance(world, a, b, height=0.15):
    """Smallest distance (m) between the segment a-b and the solids' edges."""
    segs = world.segments(height)
    p = np.asarray(a) + np.linspace(0, 1, 100)[:, None] * (np.asarray(b) - np.asarray(a))
    s0, s1 = segs[:, :2], segs[:, 2:]
    e = s1 - s0
    t = np.clip(((p[:, None, :] - s0) * e).sum(-1) / (e * e).sum(-1), 0, 1)
    q = s0 + t[..., None] * e
    return float(np.linalg.norm(p[:, None, :] - q, axis=-1).min())


class TestSlamGMapping(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        rospy.init_node('test_slam')
        assert wait_clock(120.0), 'no /clock'
        cls.world = load_world()
        cls.tf = tf2_ros.Buffer(rospy.Duration(120.0))
        cls.listener = tf2_ros.TransformListener(cls.tf)
        cls.truth = Recorder('/my_robot/ground_truth', Odometry, queue_size=200)
        cls.maps = Recorder('/map', OccupancyGrid, queue_size=5)
        cls.meta = Recorder('/map_metadata', MapMetaData, queue_size=5)
        cls.entropy = Recorder('/slam_gmapping/entropy', Float64)
        cls.log = Recorder('/rosout', Log, queue_size=1000)
        cls.map_odom = []                      # (receipt sim time, stamp) of map -> odom
        rospy.Subscriber('/tf', TFMessage, cls._on_tf, queue_size=1000)
        cls.left = rospy.Publisher('/my_robot/joint_left_controller/command', Float64,
                                   queue_size=1)
        cls.right = rospy.Publisher('/my_robot/joint_right_controller/command', Float64,
                                    queue_size=1)
        cls.bad_scans = rospy.Publisher('/my_robot/laser/scan', LaserScan, queue_size=5)
        cls.samples = []                       # (stamp, slam pose, odom pose)
        cls.drive_ok = cls._drive()

    @classmethod
    def _on_tf(cls, msg):
        for t in msg.transforms:
            if t.header.frame_id == 'map' and t.child_frame_id == 'odom':
                cls.map_odom.append((rospy.get_time(), t.header.stamp.to_sec()))

    # ------------------------------------------------------------ the drive
    @classmethod
    def _pose(cls, target, stamp=rospy.Time(0)):
        t = cls.tf.lookup_transform(target, 'base_link', stamp, rospy.Duration(1.0))
        tr = t.transform.translation
        return t.header.stamp, np.array([tr.x, tr.y, yaw_from_quaternion(t.transform.rotation)])

    @classmethod
    def _wheels(cls, v, w):
        cls.left.publish(Float64((v - w * D / 2) / RHO))
        cls.right.publish(Float64((v + w * D / 2) / RHO))

    @classmethod
    def _sample(cls):
        """The SLAM pose (map -> base_link) and the odometry's, at the same stamp."""
        try:
            stamp, slam = cls._pose('map')
            _, odom = cls._pose('odom', stamp)
        except tf2_ros.TransformException as e:
            rospy.logwarn('test_slam: no pose sample: %s', e)
            return
        cls.samples.append((stamp.to_sec(), slam, odom))

    @classmethod
    def _drive(cls):
        if not wait_for(lambda: cls.left.get_num_connections() and cls.right.get_num_connections()
                        and cls.truth.count > 0
                        and cls.tf.can_transform('map', 'base_link', rospy.Time(0)), 120.0):
            rospy.logerr('test_slam: no wheel subscribers or no tf map -> base_link')
            return False
        rate = rospy.Rate(20.0)                # sim time
        route = RouteFollower(WAYPOINTS, v=V, w_max=W_MAX, spin=2 * math.pi)
        last_sample, bad_sent = 0.0, False
        t_end = rospy.get_time() + 200.0
        while not rospy.is_shutdown() and rospy.get_time() < t_end:
            p = cls.truth.last.pose.pose
            now = rospy.get_time()
            if now - last_sample >= 0.5:
                cls._sample()
                last_sample = now
            cmd = route.command(p.position.x, p.position.y, yaw_from_quaternion(p.orientation))
            if cmd is None:
                break
            cls._wheels(*cmd)
            if len(route.goals) == 1 and not bad_sent:
                cls._send_bad_scans()
                bad_sent = True
            rate.sleep()
        cls._wheels(0.0, 0.0)
        wait_sim(3.0)                          # let the last map update come out
        cls._sample()
        return route.done

    @classmethod
    def _send_bad_scans(cls):
        """A scan with the wrong beam count and one of NaNs: refused, nothing breaks."""
        m = LaserScan()
        m.header.frame_id = 'laser'
        m.header.stamp = rospy.Time.now()
        m.angle_min, m.angle_max = -1.0, 1.0
        m.angle_increment = 2.0 / 99
        m.range_min, m.range_max = 0.15, 4.0
        m.ranges = [1.0] * 100
        for _ in range(3):                     # the node keeps one scan in its queue
            cls.bad_scans.publish(m)
            rospy.sleep(0.1)
        m.angle_min, m.angle_max = -3.14, 3.14
        m.angle_increment = 6.28 / 359
        m.ranges = [float('nan')] * 360
        cls.bad_scans.publish(m)

    def _truth_at(self, stamps):
        gt = [(m.header.stamp.to_sec(), m.pose.pose) for _, m in self.truth.snapshot()]
        t = np.array([s for s, _ in gt])
        poses = np.array([[p.position.x, p.position.y, yaw_from_quaternion(p.orientation)] for _, p in gt])
        return interpolate_poses(stamps, t, poses)

    # ------------------------------------------------------------ the checks
    def test_0_route_is_clear_and_driven(self):
        route = [START[:2]] + WAYPOINTS
        for a, b in zip(route, route[1:]):
            self.assertGreater(clearance(self.world, a, b), ROBOT_RADIUS + 0.3, (a, b))
        self.assertTrue(self.drive_ok, 'the scripted drive did not finish')
        self.assertGreater(len(self.samples), 60)
        contacts = rospy.wait_for_message('/my_robot/collisions', UInt32, timeout=30.0)
        self.assertEqual(contacts.data, 0)

    def test_1_slam_pose_beats_raw_odometry(self):
        st = np.array([s for s, _, _ in self.samples])
        slam = np.array([p for _, p, _ in self.samples])
        odom = np.array([p for _, _, p in self.samples])
        truth = self._truth_at(st)
        e_slam, h_slam = pose_error(slam, truth)
        e_odom, h_odom = pose_error(odom, truth)
        rospy.loginfo('test_slam: final position error SLAM %.3f m, odometry %.3f m; heading '
                      '%.2f vs %.2f deg; RMS over %d samples %.3f vs %.3f m; max %.3f vs %.3f m',
                      e_slam[-1], e_odom[-1], math.degrees(h_slam[-1]), math.degrees(h_odom[-1]),
                      len(st), np.sqrt(np.mean(e_slam ** 2)), np.sqrt(np.mean(e_odom ** 2)),
                      e_slam.max(), e_odom.max())
        # the noise must make the odometry drift, or the comparison says nothing
        self.assertGreater(e_odom[-1], 0.3)
        # the corridor between the start room and room 3 has few walls in the laser's
        # 4 m: there matches fall below minimumScore and the odometry leads; without
        # slip noise that alone leaves 0.04-0.07 m (bench/bench_slam.py)
        self.assertLess(e_slam[-1], 0.2)
        self.assertLess(e_slam[-1], 0.5 * e_odom[-1])
        self.assertLess(np.sqrt(np.mean(e_slam ** 2)), 0.5 * np.sqrt(np.mean(e_odom ** 2)))
        self.assertLess(math.degrees(h_slam[-1]), 3.0)

    def test_2_map_agrees_with_the_world(self):
        self.assertTrue(wait_for(lambda: self.maps.count > 0, 30.0))
        m = self.maps.last
        self.assertEqual(m.header.frame_id, 'map')
        self.assertAlmostEqual(m.info.resolution, 0.05, places=6)
        # the known area only (grown as the map grows), inside the configured -1..15 m,
        # its corner on the 16-cell tiles' lattice from (-1, -1)
        self.assertLessEqual(m.info.width, 320)
        self.assertLessEqual(m.info.height, 320)
        for v in (m.info.origin.position.x, m.info.origin.position.y):
            tiles = (v + 1.0) / (16 * 0.05)
            self.assertAlmostEqual(tiles, round(tiles), places=6)
            self.assertGreaterEqual(round(tiles), 0)
        data = np.array(m.data, np.int8).reshape(m.info.height, m.info.width)
        self.assertEqual(set(np.unique(data)) - {-1, 0, 100}, set())
        # recall over the true walls in view of the true path (evaluation/scoring.py)
        path = [(msg.pose.pose.position.x, msg.pose.pose.position.y)
                for _, msg in self.truth.snapshot()]
        a = map_agreement(data, m.info.resolution,
                          (m.info.origin.position.x, m.info.origin.position.y), self.world, path)
        rospy.loginfo('test_slam: map vs the true world: %s', a)
        # kept for a look at what disagrees (ROS_HOME is .ws/ros_home under make)
        np.save(os.path.join(os.environ.get('ROS_HOME', '/tmp'), 'test_slam_map.npy'), data)
        self.assertGreater(a.known, 20000)         # start room, corridor and room 3
        self.assertGreaterEqual(a.precision, 0.85)
        self.assertGreaterEqual(a.recall, 0.85)
        meta = self.meta.last
        self.assertEqual((meta.width, meta.height, meta.resolution),
                         (m.info.width, m.info.height, m.info.resolution))
        # map_update_interval 1 s: the maps came at most once a second of scan time
        stamps = np.array([msg.header.stamp.to_sec() for _, msg in self.maps.snapshot()])
        if len(stamps) > 1:
            self.assertGreaterEqual(np.diff(stamps).min(), 0.999)

    def test_3_map_to_odom_period_and_future_dating(self):
        recs = [(r, s) for r, s in self.map_odom if r > 5.0]
        self.assertGreater(len(recs), 50)
        r = np.array(recs)
        period = np.median(np.diff(r[:, 1]))
        ahead = np.median(r[:, 1] - r[:, 0])
        rospy.loginfo('test_slam: map -> odom every %.3f s, stamped %.3f s ahead', period, ahead)
        self.assertAlmostEqual(period, 0.1, delta=0.02)
        self.assertGreater(ahead, 0.05)
        self.assertLess(ahead, 0.15)

    def test_4_entropy(self):
        self.assertGreater(self.entropy.count, 10)
        values = [m.data for _, m in self.entropy.snapshot()]
        self.assertTrue(all(0.0 <= v <= math.log(80) + 1e-6 for v in values))

    def test_5_bad_scans_did_no_harm(self):
        """The wrong-sized scan was refused with a warning; the node went on mapping."""
        refused = [m.msg for _, m in self.log.snapshot()
                   if m.name == '/slam_gmapping' and m.level == Log.WARN
                   and 'scan refused: 100 beams' in m.msg]
        self.assertTrue(refused)
        self.assertTrue(self.drive_ok)
        stamps = [msg.header.stamp.to_sec() for _, msg in self.maps.snapshot()]
        self.assertGreater(max(stamps), self.samples[-1][0] - 10.0)


if __name__ == '__main__':
    rostest.rosrun('progetto_esame', 'test_slam', TestSlamGMapping)
