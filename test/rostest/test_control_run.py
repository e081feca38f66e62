#!/usr/bin/env python3
"""rostest of odom + control on the simulator, driven by scripted_planner.py.

Records what the nodes publish during the whole script (~70 s of motion), then
checks it against the simulator's ground truth: odometry error, tracking error,
wheel command limits, the shape of the path, no contact; in the ``straight``
scenario also stay_still, turn in place and the stale-planner stop that follow.

:ROS Parameters:
    (the scenario, straight | figure8, is the first argument), ``~x0 ~y0 ~yaw0`` (the start pose given to
    the simulator and odometry), ``~settle`` (s after the motion starts before the
    tracking error counts, 2), ``~save`` (.npz path for bench/bench_control.py;
    empty: nothing saved). The script is read from ``/scripted_planner/phases``.
"""
import math
import os
import sys
import time
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from std_msgs.msg import Float64, String, UInt32

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from helpers import Recorder, wait_clock, wait_for  # noqa: E402

from progetto_esame.common.geometry import wrap_angle, yaw_from_quaternion  # noqa: E402
from progetto_esame.common.robot_model import load_robot_model  # noqa: E402
from progetto_esame.common.world import load_world  # noqa: E402
from progetto_esame.control.tracking import ControlParams, max_wheel_speed  # noqa: E402
from progetto_esame.msg import odom_msg, planner_msg  # noqa: E402

ODOM_POS_MAX = 8e-3            # m, the report's figures 19-22
ODOM_YAW_MAX = math.radians(1.0)
TRACK_POS_MAX = 7e-3           # m, figures 23-26
TRACK_YAW_MAX = math.radians(2.0)
ROBOT_RADIUS = load_robot_model().base_radius   # m (the URDF's chassis)
P = ControlParams()



def stamp(m):
    return m.header.stamp.to_sec()


def set_niceness(node, niceness):
    """Sets the CPU niceness of ``node``'s process (None: this process).

    The simulator does not wait for anybody: on a loaded machine (other sessions'
    simulations and tests on the 2 cores) it kept stepping while odom, control or
    the planner waited for a CPU, and the robot drove on stale commands for up to
    0.4 s of sim time (18 mm, 3.9 deg of tracking error). So the simulator is made
    nicer (+10) and the nodes under test less nice (-5, needs root: otherwise a
    warning and nothing changes): they get the CPU first, the simulator slows down
    instead. On an idle machine nothing changes.
    """
    import xmlrpc.client

    import rosgraph
    try:
        pid = os.getpid()
        if node is not None:
            api = rosgraph.Master(rospy.get_name()).lookupNode(node)
            pid = int(xmlrpc.client.ServerProxy(api).getPid(rospy.get_name())[2])
        os.setpriority(os.PRIO_PROCESS, pid, niceness)
        rospy.loginfo('%s (pid %d) now at niceness %d', node or rospy.get_name(), pid, niceness)
    except Exception as e:   # noqa: BLE001 (a test aid, never a reason to fail)
        rospy.logwarn('could not set the niceness of %s to %d: %s', node, niceness, e)


class Run:
    """Everything recorded, as numpy arrays (columns documented per attribute)."""

    def __init__(self, recs, phases):
        def arr(name, row):
            return np.array([row(m) for _, m in recs[name].snapshot()], dtype=float)
        # t, x, y, yaw, vel_x, vel_y, w
        self.odom = arr('odom', lambda m: (stamp(m), m.position.x, m.position.y, m.yaw,
                                           m.vel_x, m.vel_y, m.w))
        # t, x, y, yaw, v (child frame x), omega
        self.gt = arr('gt', lambda m: (stamp(m), m.pose.pose.position.x, m.pose.pose.position.y,
                                       yaw_from_quaternion(m.pose.pose.orientation),
                                       m.twist.twist.linear.x, m.twist.twist.angular.z))
        self.err = arr('err', lambda m: (stamp(m), m.vector.x, m.vector.y, m.vector.z))
        self.cmd = arr('cmd', lambda m: (stamp(m), m.twist.linear.x, m.twist.angular.z))
        self.des = arr('des', lambda m: (stamp(m), m.pose.position.x, m.pose.position.y,
                                         yaw_from_quaternion(m.pose.orientation)))
        # receive time (sim s), command (rad/s)
        self.left = np.array([(t, m.data) for t, m in recs['left'].snapshot()])
        self.right = np.array([(t, m.data) for t, m in recs['right'].snapshot()])
        self.nav = [m for _, m in recs['nav'].snapshot()]
        # receive time (sim s), acc_x, acc_y, theta_acc, stay_still
        self.planner = np.array([(t, m.acc_x, m.acc_y, m.theta_acc, m.stay_still)
                                 for t, m in recs['planner'].snapshot()], dtype=float)
        self.phases = phases                      # [(type, t0, t1)]
        self.odom_vs_gt = self._match(self.odom, self.gt)
        self.des_vs_gt = self._match(self.des, self.gt)

    @staticmethod
    def _match(a, gt):
        """t, ex, ey, eyaw of ``a`` minus the ground truth at the same stamp (0.1 ms)."""
        index = {int(round(t * 1e4)): i for i, t in enumerate(gt[:, 0])}
        rows = []
        for r in a:
            i = index.get(int(round(r[0] * 1e4)))
            if i is not None:
                g = gt[i]
                rows.append((r[0], r[1] - g[1], r[2] - g[2], wrap_angle(r[3] - g[3])))
        return np.array(rows).reshape(-1, 4)

    def phase(self, kind, nth=0):
        """(t0, t1) of the nth phase of this type."""
        found = [(t0, t1) for k, t0, t1 in self.phases if k == kind]
        return found[nth]

    @staticmethod
    def window(a, t0, t1):
        return a[(a[:, 0] >= t0) & (a[:, 0] < t1)]

    def save(self, path):
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        np.savez(path, odom=self.odom, gt=self.gt, err=self.err, cmd=self.cmd, des=self.des,
                 left=self.left, right=self.right, planner=self.planner,
                 odom_vs_gt=self.odom_vs_gt,
                 des_vs_gt=self.des_vs_gt,
                 phases=np.array([(k, t0, t1) for k, t0, t1 in self.phases], dtype=object),
                 allow_pickle=True)


class ControlRunChecks(unittest.TestCase):
    """Checks common to every scenario."""

    scenario = None
    motion = None                     # the phase type the accuracy is measured on

    @classmethod
    def setUpClass(cls):
        rospy.init_node('test_control_run')
        gp = rospy.get_param
        cls.start = tuple(float(gp('~' + k)) for k in ('x0', 'y0', 'yaw0'))
        cls.settle = float(gp('~settle', 2.0))
        script = gp('/scripted_planner/phases')
        cls.world = load_world()
        cls.tf = tf2_ros.Buffer(cache_time=rospy.Duration(600.0))
        cls.tf_listener = tf2_ros.TransformListener(cls.tf)
        recs = {
            'odom': Recorder('/my_robot/odom', odom_msg),
            'nav': Recorder('/my_robot/odometry', Odometry),
            'gt': Recorder('/my_robot/ground_truth', Odometry),
            'err': Recorder('/control/tracking_error', Vector3Stamped),
            'cmd': Recorder('/control/cmd_vel', TwistStamped),
            'des': Recorder('/control/desired_pose', PoseStamped),
            'left': Recorder('/my_robot/joint_left_controller/command', Float64),
            'right': Recorder('/my_robot/joint_right_controller/command', Float64),
            'phase': Recorder('/scripted_planner/phase', String),
            'planner': Recorder('/my_robot/cmd_planner', planner_msg),
        }
        cls.collisions = Recorder('/my_robot/collisions', UInt32)
        assert wait_clock(120.0), 'no /clock'
        set_niceness('/sim_bridge', 10)
        for node in ('/odom', '/control', '/scripted_planner', None):
            set_niceness(node, -5)
        # the script: the planner's start delay, the phases, then stay_still for ever
        n_phases = len(script) + 2
        wall0 = time.monotonic()
        total = sum(float(p['duration']) for p in script)
        ok = wait_for(lambda: recs['phase'].count >= n_phases, 60.0 + 8.0 * total, poll=0.5)
        assert ok, 'the script did not finish: phases seen %s' % [
            m.data for _, m in recs['phase'].snapshot()]
        t_end = float(recs['phase'].last.data.split()[1])
        wait_for(lambda: rospy.get_time() > t_end + 1.0, 30.0)
        starts = [(m.data.split()[0], float(m.data.split()[1]))
                  for _, m in recs['phase'].snapshot()]
        phases = [(k, t0, starts[i + 1][1] if i + 1 < len(starts) else rospy.get_time())
                  for i, (k, t0) in enumerate(starts)]
        cls.data = Run(recs, phases)
        rospy.loginfo('control run %s: %.1f s of sim time in %.1f s of wall time; phases %s',
                      cls.scenario, rospy.get_time(), time.monotonic() - wall0,
                      ['%s %.1f-%.1f' % p for p in phases])
        save = gp('~save', '')
        if save:
            cls.data.save(save)

    # ---------------------------------------------------------------- odometry
    def test_odom_messages(self):
        r = self.data
        self.assertGreater(len(r.odom), 5000)
        first = r.odom[0]
        self.assertLess(math.hypot(first[1] - self.start[0], first[2] - self.start[1]), 2e-3)
        self.assertLess(abs(wrap_angle(first[3] - self.start[2])), 1e-2)
        st = r.odom[:, 0]
        rate = (len(st) - 1) / (st[-1] - st[0])
        rospy.loginfo('my_robot/odom at %.2f Hz of sim time', rate)
        self.assertAlmostEqual(rate / 100.0, 1.0, delta=0.05)
        self.assertTrue(np.all(np.diff(st) > 0))
        nav = r.nav[len(r.nav) // 2]
        self.assertEqual((nav.header.frame_id, nav.child_frame_id), ('odom', 'base_link'))
        for cov in (nav.pose.covariance, nav.twist.covariance):
            c = np.array(cov).reshape(6, 6)
            self.assertTrue(np.isfinite(c).all() and (np.diag(c) > 0).all())
        # velocities: world-frame odom vs the true child-frame speed, over the motion
        t0, t1 = r.phase(self.motion)
        od = r.window(r.odom, t0 + self.settle, t1)
        gt = {int(round(t * 1e4)): v for t, v in zip(r.gt[:, 0], r.gt[:, 4])}
        pairs = [(math.hypot(o[4], o[5]), gt[int(round(o[0] * 1e4))]) for o in od
                 if int(round(o[0] * 1e4)) in gt]
        dv = np.array([a - b for a, b in pairs])
        rospy.loginfo('odometry speed vs truth: mean %.2e, max %.2e m/s', dv.mean(),
                      np.abs(dv).max())
        self.assertGreater(len(pairs), 1000)
        self.assertLess(np.abs(dv).mean(), 5e-4)

    def test_tf_is_the_odometry(self):
        """odom -> base_link at the stamps both share (every 50 ms) equals /my_robot/odom."""
        r = self.data
        t0, t1 = r.phase(self.motion)
        checked = 0
        for row in r.window(r.odom, t0, t1):
            ns = int(round(row[0] * 1e9))
            if ns % 500000000:                  # every 0.5 s (stamps are exact ns)
                continue
            tr = self.tf.lookup_transform('odom', 'base_link', rospy.Time(0, 0) + rospy.Duration(
                ns // 1000000000, ns % 1000000000))
            tt = tr.transform
            self.assertAlmostEqual(tt.translation.x, row[1], places=6)
            self.assertAlmostEqual(tt.translation.y, row[2], places=6)
            self.assertAlmostEqual(wrap_angle(yaw_from_quaternion(tt.rotation) - row[3]), 0.0, places=6)
            checked += 1
        self.assertGreater(checked, 20)

    def test_odometry_accuracy(self):
        """Position error norm < 8e-3 m and yaw error < 1 deg over the whole run."""
        e = self.data.odom_vs_gt
        t0, t1 = self.data.phase(self.motion)
        self.assertGreater(t1 - t0, 70.0)
        self.assertGreater(e[-1, 0] - t0, 70.0)
        pos, yaw = np.hypot(e[:, 1], e[:, 2]), np.abs(e[:, 3])
        rospy.loginfo('odometry vs ground truth (%s, %d samples, %.1f s): position max %.2e '
                      'rms %.2e m, yaw max %.3f rms %.3f deg', self.scenario, len(e),
                      e[-1, 0] - e[0, 0], pos.max(), np.sqrt((pos ** 2).mean()),
                      math.degrees(yaw.max()), math.degrees(np.sqrt((yaw ** 2).mean())))
        self.assertGreater(len(e), 7000)
        self.assertLess(pos.max(), ODOM_POS_MAX)
        self.assertLess(yaw.max(), ODOM_YAW_MAX)

    # ----------------------------------------------------------------- control
    def test_tracking_accuracy(self):
        """Once converged: centre error < 7e-3 m, orientation error < 2 deg."""
        r = self.data
        t0, t1 = r.phase(self.motion)
        e = r.window(r.err, t0 + self.settle, t1)
        # one per odometry message; the control skips stale ones after a stall
        self.assertGreater(len(e), 0.8 * 100.0 * (t1 - t0 - self.settle))
        pos, yaw = np.hypot(e[:, 1], e[:, 2]), np.abs(e[:, 3])
        true = r.window(r.des_vs_gt, t0 + self.settle, t1)
        tpos = np.hypot(true[:, 1], true[:, 2])
        rospy.loginfo('tracking error (%s): position max %.2e rms %.2e m, yaw max %.3f rms '
                      '%.3f deg; reference vs ground truth: position max %.2e m, yaw max %.3f '
                      'deg', self.scenario, pos.max(), np.sqrt((pos ** 2).mean()),
                      math.degrees(yaw.max()), math.degrees(np.sqrt((yaw ** 2).mean())),
                      tpos.max(), math.degrees(np.abs(true[:, 3]).max()))
        self.assertLess(pos.max(), TRACK_POS_MAX)
        self.assertLess(yaw.max(), TRACK_YAW_MAX)
        # the robot really is where the reference is: both errors together
        self.assertLess(tpos.max(), TRACK_POS_MAX + ODOM_POS_MAX)
        self.assertLess(np.abs(true[:, 3]).max(), TRACK_YAW_MAX + ODOM_YAW_MAX)

    def test_wheel_commands_within_limits(self):
        r = self.data
        limit = max_wheel_speed(P)                       # 3 rad/s
        for side in (r.left, r.right):
            self.assertGreater(len(side), 5000)
            self.assertLessEqual(np.abs(side[:, 1]).max(), limit + 1e-9)
            self.assertGreater(np.abs(side[:, 1]).max(), 1.5)       # it did drive
        self.assertLessEqual(np.abs(r.cmd[:, 1]).max(), P.v_max + 1e-12)
        self.assertLessEqual(np.abs(r.cmd[:, 2]).max(), P.omega_max + 1e-12)
        rospy.loginfo('wheel commands: max |left| %.3f, |right| %.3f rad/s (limit %.3f)',
                      np.abs(r.left[:, 1]).max(), np.abs(r.right[:, 1]).max(), limit)

    def test_no_contact_and_clear_of_every_solid(self):
        r = self.data
        angles = np.linspace(-math.pi, math.pi, 72, endpoint=False)
        closest = min(self.world.raycast(x, y, angles, 1.0).min()
                      for x, y in r.gt[::100, 1:3])
        rospy.loginfo('closest solid to the robot centre: %.3f m', closest)
        self.assertGreater(closest, ROBOT_RADIUS + 0.1)
        self.assertEqual(self.collisions.last.data, 0)


class StraightChecks(ControlRunChecks):
    """A straight run, then stay_still, a turn in place and a stale planner."""

    scenario = 'straight'
    motion = 'straight'

    def test_path_is_straight(self):
        r = self.data
        t0, t1 = r.phase('straight')
        g = r.window(r.gt, t0, t1)
        c, s = math.cos(self.start[2]), math.sin(self.start[2])
        along = (g[:, 1] - self.start[0]) * c + (g[:, 2] - self.start[1]) * s
        across = -(g[:, 1] - self.start[0]) * s + (g[:, 2] - self.start[1]) * c
        rospy.loginfo('straight: %.3f m along, %.2e m across at most', along[-1],
                      np.abs(across).max())
        self.assertGreater(along[-1], 4.0)
        self.assertLess(np.abs(across).max(), 0.01)
        self.assertLess(np.abs([wrap_angle(y - self.start[2]) for y in g[:, 3]]).max(),
                        math.radians(1.0))

    def _stopped_within(self, t0, t1, delay):
        """Wheel commands all zero from ``delay`` s into the window, and the robot still.

        The window's ends are the planner's sim time, the commands' the test's receive
        time: on a loaded machine the two processes' /clock differ by tens of ms, hence
        the 0.1 s margins."""
        r = self.data
        for side in (r.left, r.right):
            w = r.window(side, t0 + delay, t1 - 0.1)
            self.assertGreater(len(w), 10)
            self.assertTrue(np.all(w[:, 1] == 0.0), w[w[:, 1] != 0.0][:5])
        g = r.window(r.gt, t0 + delay + 0.3, t1 - 0.1)
        self.assertLess(np.abs(g[:, 4]).max(), 1e-3)
        self.assertLess(np.abs(g[:, 5]).max(), 1e-2)

    def test_stay_still_stops_at_once(self):
        t0, t1 = self.data.phase('stay', 1)
        self._stopped_within(t0, t1, 0.1)

    def test_turn_in_place(self):
        r = self.data
        t0, t1 = r.phase('turn')
        g = r.window(r.gt, t0, t1)
        turned = np.sum([wrap_angle(b - a) for a, b in zip(g[:-1, 3], g[1:, 3])])
        drift = np.hypot(g[:, 1] - g[0, 1], g[:, 2] - g[0, 2]).max()
        rospy.loginfo('turn in place: %.3f rad counter-clockwise, position drift %.2e m',
                      turned, drift)
        self.assertGreater(turned, 1.2)     # 8 s, omega_d ramps up to 0.2475 rad/s
        self.assertLess(drift, 5e-3)
        e = r.window(r.err, t0 + 2.0, t1)
        self.assertLess(np.abs(e[:, 3]).max(), TRACK_YAW_MAX)

    def test_stale_planner_stops_the_robot(self):
        t0, t1 = self.data.phase('silent')
        timeout = rospy.get_param('/control/planner_timeout')
        for side in (self.data.left, self.data.right):
            w = self.data.window(side, t0, t0 + timeout - 0.1)
            self.assertTrue(np.any(w[:, 1] != 0.0))       # still turning before the timeout
        self._stopped_within(t0, t1, timeout + 0.25)


class Figure8Checks(ControlRunChecks):
    """Two tangent circles, counter-clockwise then clockwise: one figure-eight."""

    scenario = 'figure8'
    motion = 'figure8'

    def test_path_is_a_figure_eight(self):
        r = self.data
        t0, t1 = r.phase('figure8')
        g = r.window(r.gt, t0, t1)
        heading = self.start[2] + np.concatenate(
            [[0.0], np.cumsum([wrap_angle(b - a) for a, b in zip(g[:-1, 3], g[1:, 3])])])
        length = np.hypot(np.diff(g[:, 1]), np.diff(g[:, 2])).sum()
        back = math.hypot(g[-1, 1] - self.start[0], g[-1, 2] - self.start[1])
        rospy.loginfo('figure-eight: length %.3f m, heading up to %+.3f rad then back to '
                      '%+.3f rad, ends %.3f m from the start', length,
                      heading.max() - self.start[2], heading[-1] - self.start[2], back)
        self.assertGreater(length, 4.0)
        self.assertGreater(heading.max() - self.start[2], 1.9 * math.pi)
        self.assertLess(abs(heading[-1] - self.start[2]), 0.3)
        self.assertLess(back, 0.15)


if __name__ == '__main__':
    # the scenario is the first argument: test_control_run.py straight|figure8
    _classes = {'straight': StraightChecks, 'figure8': Figure8Checks}
    _scenario = next((a for a in rospy.myargv(sys.argv)[1:] if a in _classes), None)
    if _scenario is None:
        sys.exit('usage: test_control_run.py straight|figure8')
    rostest.rosrun('progetto_esame', 'test_control_' + _scenario, _classes[_scenario])
