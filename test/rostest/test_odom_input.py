#!/usr/bin/env python3
"""rostest of the odom node on synthetic encoder readings, bad ones mixed in.

Constant wheel speeds from (1, 2, 0.5): the true path is an exact arc. Among the
readings: a missing joint, NaN, a repeated stamp, a late (out-of-order) one, the
joints in the other order, an extra joint, and angles wrapped to [-pi, pi) for the
second half. The node must skip the bad ones without losing motion: the published
pose is the arc, every message continues the previous one, the tf says the same.
"""
import math
import os
import sys
import threading
import unittest

import rospy
import rostest
import tf2_ros
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import Time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from helpers import Recorder, wait_for  # noqa: E402

from progetto_esame.common.geometry import wrap_angle  # noqa: E402
from progetto_esame.msg import odom_msg  # noqa: E402

RHO, D = 0.033, 0.24
START = (1.0, 2.0, 0.5)
WL, WR = 1.0, 2.0                    # rad/s
T0, DT, N = 100.0, 0.001, 2000       # 2 s of readings at 1 kHz


def arc(t):
    """The true pose after t s."""
    v, w = RHO * (WL + WR) / 2.0, RHO * (WR - WL) / D
    x0, y0, th0 = START
    th = th0 + w * t
    return (x0 + v / w * (math.sin(th) - math.sin(th0)),
            y0 - v / w * (math.cos(th) - math.cos(th0)), th)


def reading(t, pl, pr, names=('joint_left_wheel', 'joint_right_wheel')):
    m = JointState()
    m.header.stamp = rospy.Time.from_sec(t)
    m.name = list(names)
    pos = {'joint_left_wheel': pl, 'joint_right_wheel': pr, 'joint_caster': 0.3}
    m.position = [pos[n] for n in names]
    return m


class TestOdomInput(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        rospy.init_node('test_odom_input')
        cls.odom = Recorder('/my_robot/odom', odom_msg)
        cls.nav = Recorder('/my_robot/odometry', Odometry)
        cls.tf = tf2_ros.Buffer(cache_time=rospy.Duration(30.0))
        cls.tf_listener = tf2_ros.TransformListener(cls.tf)
        # the node's lockstep answer paces the feed (no sleeps): at most 20 readings
        # ahead of what it has published
        answered = {'t': -1.0}
        cond = threading.Condition()

        def on_answer(m):
            with cond:
                answered['t'] = m.data.to_sec()
                cond.notify_all()
        rospy.Subscriber('/odom/lockstep', Time, on_answer)
        pub = rospy.Publisher('/my_robot/joint_states', JointState, queue_size=5000)
        recorders = (cls.odom.sub, cls.nav.sub)
        assert wait_for(lambda: pub.get_num_connections() > 0
                        and all(r.get_num_connections() > 0 for r in recorders), 30.0)
        for k in range(N + 1):
            t = T0 + k * DT
            pl, pr = WL * k * DT, WR * k * DT
            if k > N // 2:                               # an encoder that wraps
                pl, pr = wrap_angle(pl), wrap_angle(pr)
            bad = {300: reading(t, pl, pr, names=('joint_left_wheel',)),
                   400: reading(t, float('nan'), pr),
                   600: reading(t - 0.05, 0.0, 0.0)}     # late
            if k in bad:
                pub.publish(bad[k])
            elif k == 500:
                pub.publish(reading(t, pl, pr))
                pub.publish(reading(t, pl, pr))          # repeated
            elif k == 700:
                pub.publish(reading(t, pl, pr, names=('joint_right_wheel', 'joint_left_wheel')))
            elif k == 800:
                pub.publish(reading(t, pl, pr, names=('joint_caster', 'joint_left_wheel',
                                                      'joint_right_wheel')))
            else:
                pub.publish(reading(t, pl, pr))
            if k % 10 == 0:     # the first reading of each 10 ms slot is answered
                with cond:
                    cond.wait_for(lambda t=t: answered['t'] >= t - 0.0205, timeout=10.0)
        end = T0 + N * DT - 1e-6
        assert wait_for(lambda: cls.odom.last is not None and cls.nav.last is not None
                        and cls.odom.last.header.stamp.to_sec() > end
                        and cls.nav.last.header.stamp.to_sec() > end, 30.0)
        assert wait_for(lambda: cls.tf.can_transform('odom', 'base_link',
                                                     rospy.Time.from_sec(T0 + 1.5)), 30.0)

    def test_pose_is_the_exact_arc(self):
        msgs = [m for _, m in self.odom.snapshot()]
        self.assertGreater(len(msgs), 150)
        worst = 0.0
        for m in msgs:
            x, y, th = arc(m.header.stamp.to_sec() - T0)
            worst = max(worst, math.hypot(m.position.x - x, m.position.y - y),
                        abs(wrap_angle(m.yaw - th)))
        rospy.loginfo('odom input: %d messages, worst deviation from the arc %.2e', len(msgs),
                      worst)
        self.assertLess(worst, 1e-9)
        last = msgs[-1]
        self.assertAlmostEqual(last.header.stamp.to_sec(), T0 + N * DT, places=6)
        self.assertEqual((last.header.frame_id, last.child_frame_id), ('odom', 'base_link'))

    def test_no_jump_and_velocities(self):
        msgs = [m for _, m in self.odom.snapshot()]
        v, w = RHO * (WL + WR) / 2.0, RHO * (WR - WL) / D
        for a, b in zip(msgs, msgs[1:]):
            dt = b.header.stamp.to_sec() - a.header.stamp.to_sec()
            self.assertGreater(dt, 0.0)
            step = math.hypot(b.position.x - a.position.x, b.position.y - a.position.y)
            self.assertLess(step, v * dt * 1.001)
        for m in msgs[5:]:      # (stamps are whole ns: 1e-7 of a 10 ms window)
            self.assertAlmostEqual(math.hypot(m.vel_x, m.vel_y) / v, 1.0, delta=1e-6)
            self.assertAlmostEqual(math.atan2(m.vel_y, m.vel_x), wrap_angle(m.yaw), places=9)
            self.assertAlmostEqual(m.w / w, 1.0, delta=1e-6)

    def test_nav_odometry_and_tf(self):
        n = self.nav.last
        self.assertEqual((n.header.frame_id, n.child_frame_id), ('odom', 'base_link'))
        self.assertAlmostEqual(n.pose.pose.position.x, self.odom.last.position.x, places=12)
        self.assertTrue(all(math.isfinite(c) for c in n.pose.covariance))
        stamp = rospy.Time.from_sec(T0 + 1.5)             # a multiple of the tf's 25 ms
        tr = self.tf.lookup_transform('odom', 'base_link', stamp, rospy.Duration(5.0))
        x, y, th = arc(1.5)
        self.assertAlmostEqual(tr.transform.translation.x, x, places=9)
        self.assertAlmostEqual(tr.transform.translation.y, y, places=9)
        self.assertAlmostEqual(2 * math.atan2(tr.transform.rotation.z, tr.transform.rotation.w),
                               wrap_angle(th), places=9)


if __name__ == '__main__':
    rostest.rosrun('progetto_esame', 'test_odom_input', TestOdomInput)
