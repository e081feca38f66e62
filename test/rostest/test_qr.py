#!/usr/bin/env python3
"""rostest of the QR detector on the simulator: the robot in room 2 facing id2.

Asserts on what the detector really published: "id2" on /opencv/qr_data within a few
seconds of sim time of the detector subscribing to the camera, nothing but "id2"
afterwards, the first-sighting log line with the robot's pose (from a fake
/my_robot/odom published here) or "pose unknown" when no pose comes, and that bad
images (wrong encoding, corrupt, empty) are skipped with a warning while decoding
goes on.
"""
import os
import sys
import threading
import time
import unittest

import rosgraph
import rospy
import rostest
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import Image
from std_msgs.msg import String, Time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from helpers import Recorder, wait_clock, wait_for, wait_sim  # noqa: E402

from progetto_esame.msg import odom_msg  # noqa: E402

CAMERA = '/my_robot/camera1/image_raw'
POSE = (8.2, 12.0, 0.175)


def subscribed(node, topic):
    """True when the master lists ``node`` among the subscribers of ``topic``."""
    _, subs, _ = rosgraph.Master('/test_qr_detector').getSystemState()
    return any(t == topic and node in nodes for t, nodes in subs)


class TestQRDetector(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        rospy.init_node('test_qr_detector')
        cls.logs = Recorder('/rosout', Log)
        cls.qr = Recorder('/opencv/qr_data', String)
        cls.qr_no_pose = Recorder('/opencv_no_pose/qr_data', String)
        cls.lockstep = Recorder('/opencv/lockstep', Time)
        # a stand-in for the odometry node: the detector reads one message of it when it
        # first sees a marker
        cls.odom = rospy.Publisher('/my_robot/odom', odom_msg, queue_size=1)
        cls._stop = threading.Event()
        threading.Thread(target=cls._publish_odom, daemon=True).start()
        assert wait_clock(120.0), 'no /clock'
        assert wait_for(lambda: subscribed('/opencv', CAMERA), 60.0), 'opencv never subscribed'
        cls.t_ready = rospy.get_time()

    @classmethod
    def tearDownClass(cls):
        cls._stop.set()

    @classmethod
    def _publish_odom(cls):
        m = odom_msg()
        m.position.x, m.position.y, m.yaw = POSE
        while not cls._stop.is_set() and not rospy.is_shutdown():
            m.header.stamp = rospy.Time.now()
            cls.odom.publish(m)
            time.sleep(0.02)

    def log_lines(self, node, level=None):
        return [m.msg for _, m in self.logs.snapshot()
                if m.name == node and (level is None or m.level == level)]

    def test_1_id2_arrives_within_seconds_and_nothing_else(self):
        self.assertTrue(wait_for(lambda: self.qr.count > 0, 120.0), 'nothing on /opencv/qr_data')
        t_first, first = self.qr.snapshot()[0]
        rospy.loginfo('first symbol %r %.2f s of sim time after the detector subscribed',
                      first.data, t_first - self.t_ready)
        self.assertEqual(first.data, 'id2')
        self.assertLess(t_first - self.t_ready, 3.0)
        wait_sim(4.0)       # 8 more camera frames at the fast profile's 2 Hz
        got = [m.data for _, m in self.qr.snapshot()]
        self.assertEqual(set(got), {'id2'})
        self.assertGreaterEqual(len(got), 3)      # it goes on decoding, frame after frame
        # every image answered on ~lockstep: sim stamps, increasing, the newest recent
        stamps = [m.data.to_sec() for _, m in self.lockstep.snapshot()]
        self.assertGreaterEqual(len(stamps), 3, 'no ~lockstep answers')
        self.assertEqual(stamps, sorted(set(stamps)))
        self.assertGreater(stamps[-1], t_first - 2.0)

    def test_2_first_sighting_is_logged_once_with_the_pose(self):
        want = "marker 'id2' found (first sighting"
        self.assertTrue(wait_for(lambda: any(want in s for s in self.log_lines('/opencv')), 60.0),
                        self.log_lines('/opencv'))
        wait_sim(1.0)
        lines = [s for s in self.log_lines('/opencv', Log.INFO) if want in s]
        self.assertEqual(len(lines), 1, lines)
        self.assertIn('robot at x 8.20 m, y 12.00 m, yaw 0.17 rad (/my_robot/odom', lines[0])
        # the other detector has no pose to report, and says so
        self.assertTrue(wait_for(lambda: any(want in s for s in self.log_lines('/opencv_no_pose')),
                                 60.0), self.log_lines('/opencv_no_pose'))
        line = [s for s in self.log_lines('/opencv_no_pose') if want in s][0]
        self.assertIn('robot pose unknown (no /nobody/odom message within 0.5 s)', line)

    def test_3_bad_images_are_skipped_with_a_warning_and_decoding_goes_on(self):
        pub = rospy.Publisher(CAMERA, Image, queue_size=1)
        self.assertTrue(wait_for(lambda: pub.get_num_connections() >= 2, 30.0))
        bad = {
            'unsupported encoding': Image(height=4, width=4, encoding='16UC1', step=8,
                                          data=bytes(32)),
            'corrupt': Image(height=720, width=1280, encoding='rgb8', step=3840, data=bytes(1000)),
            'empty': Image(height=0, width=0, encoding='rgb8', step=0, data=b''),
        }
        for why, msg in bad.items():
            def warned():
                pub.publish(msg)    # again and again: a newer camera frame may replace it
                return any('skipped an image' in s and why in s
                           for s in self.log_lines('/opencv', Log.WARN))
            self.assertTrue(wait_for(warned, 60.0, poll=0.1),
                            '%s: %s' % (why, self.log_lines('/opencv')))
        pub.unregister()
        n = self.qr.count
        self.assertTrue(wait_for(lambda: self.qr.count > n, 60.0), 'no symbol after the bad images')
        self.assertEqual(self.qr.last.data, 'id2')
        self.assertFalse(self.log_lines('/opencv', Log.ERROR))
        # and in the whole run, nothing but id2 on either detector's topic
        self.assertEqual({m.data for _, m in self.qr.snapshot()}, {'id2'})
        self.assertEqual({m.data for _, m in self.qr_no_pose.snapshot()}, {'id2'})


if __name__ == '__main__':
    rostest.rosrun('progetto_esame', 'test_qr_detector', TestQRDetector)
