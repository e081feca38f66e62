"""odom: wheel odometry of the robot from its encoders (the report's Odom node).

Integrates every ``joint_states`` reading (1000 Hz from the simulator, the report's
integration rate) with :class:`progetto_esame.control.odometry.DiffDriveOdometry`: exact
arc when omega != 0, second-order Runge-Kutta otherwise. The pose starts at the
world's start pose, so ``odom`` coincides with the world frame at t = 0 and the
positions published are world coordinates. Every stamp is the encoder reading's
(sim time).

Publish rates (sim time), chosen so that listeners do not drown: the pose is
integrated at 1000 Hz but published at ``~publish_rate`` (100 Hz: the control runs
on it, one message every 10 ms costs the control, planner and rviz little) and the
tf at ``~tf_rate`` (40 Hz: every rospy tf listener pays ~50 us per /tf message, so
1000 Hz would cost each of SLAM, planner and rviz ~5 % of a core; 40 Hz is the
laser's rate and the stamps are multiples of 25 ms, the laser's own, so a scan's
lookup finds a transform at its exact stamp and interpolation is never needed).
The published velocity is the mean over the publish period (exact for the
distance travelled; the per-reading velocity carries the physics' jitter).

Bad readings are skipped with a throttled warning and lose no motion (the next good
reading's angle differences contain it): NaN, a missing joint, repeated or
out-of-order stamps, an implausible jump. Dropped readings (gaps in the stamps)
lose nothing either; their count is logged every ``~stats_period`` s.

Lockstep: ``~lockstep`` (std_msgs/Time) carries the stamp of the newest reading
published, after its odometry message or tf is out
(progetto_esame.nodes.common.LockstepAnswer). The very first reading is published
(the start pose, zero velocity), so the simulator's first slot is answered too.

Topics are relative to the node's namespace (launch/control.launch remaps them to
``/my_robot/...``).

:ROS Publishers:
    ``odom`` (progetto_esame/odom_msg): world-frame position, yaw, world-frame
    vel_x, vel_y (m/s), w (rad/s); header.frame_id ``~frame_id``, child ``~child_frame_id``
    ``odometry`` (nav_msgs/Odometry): the same estimate for rviz and ROS
    tools, frame ``~frame_id``, child ``~child_frame_id``, twist in the child frame,
    finite covariances growing with the distance and rotation travelled
    tf ``~frame_id -> ~child_frame_id`` (odom -> base_link)
:ROS Subscribers:
    ``joint_states`` (sensor_msgs/JointState): encoder angles (rad) of
    ``~left_joint`` and ``~right_joint``
:ROS Parameters:
    ``~rho`` wheel radius (m), ``~D`` wheel separation (m): default the URDF's
    (``~urdf``, default the package's my_robot.urdf), 0.033 and 0.24;
    ``~x0 ~y0 ~yaw0`` start pose (m, rad), default the start of the world file ``~world``
    (default the package's config/world.yaml);
    ``~publish_rate`` (Hz, 100; 0 = every reading), ``~tf_rate`` (Hz, 40; 0 = every
    reading, < 0 = no tf), ``~frame_id`` (odom), ``~child_frame_id`` (base_link),
    ``~left_joint`` (joint_left_wheel), ``~right_joint`` (joint_right_wheel),
    ``~max_wheel_speed`` (rad/s, 50: faster changes are encoder jumps),
    covariance model ``~var_xy0 ~var_xy_per_m ~var_yaw0 ~var_yaw_per_m
    ~var_yaw_per_rad ~var_v ~var_omega``, ``~stats_period`` (s of sim time, 30; 0 = never).
    All: progetto_esame.control.params.OdomParams.
"""
import math
import warnings

import rospy
import tf2_ros
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from progetto_esame.common.rates import RateLimiter
from progetto_esame.common.robot_model import load_robot_model
from progetto_esame.common.world import WorldFileError, default_world_path, load_world
from progetto_esame.control.odometry import (
    DiffDriveOdometry,
    VelocityWindow,
    pose_covariance,
    twist_covariance,
)
from progetto_esame.control.params import OdomParams
from progetto_esame.msg import odom_msg
from progetto_esame.nodes.common import LockstepAnswer, read_params


class OdomNode:
    """Holds the odometry, its publishers and the statistics of the readings."""

    def __init__(self):
        prm = read_params(OdomParams, 'odom')
        model = load_robot_model(prm.urdf or None)
        rho = model.wheel_radius if prm.rho is None else prm.rho
        sep = model.wheel_separation if prm.D is None else prm.D
        start = self._start_pose(prm)
        self.odo = DiffDriveOdometry(rho, sep, *start, max_wheel_speed=prm.max_wheel_speed)
        self.joints = (prm.left_joint, prm.right_joint)
        self.frame_id = prm.frame_id
        self.child_frame_id = prm.child_frame_id
        self.cov_args = {k: getattr(prm, k) for k in (
            'var_xy0', 'var_xy_per_m', 'var_yaw0', 'var_yaw_per_m', 'var_yaw_per_rad')}
        self.twist_cov = twist_covariance(prm.var_v, prm.var_omega)
        self.pub_every = RateLimiter.from_hz(prm.publish_rate, zero='every')
        self.tf_every = RateLimiter.from_hz(prm.tf_rate, zero='every')
        self.stats_period = prm.stats_period
        self.vel = VelocityWindow()
        self._index = {}
        self._stats = {'readings': 0, 'integrated': 0, 'gaps': 0, 'max_dt': 0.0}
        self._skips = {}
        self._min_dt = None
        self._next_stats = None
        rospy.loginfo('odom: rho %.4f m, D %.4f m, start (%.3f, %.3f, %.3f), frames %s -> %s',
                      rho, sep, start[0], start[1], start[2], self.frame_id, self.child_frame_id)

        # written in this thread (queue_size=None): every subscriber has the message
        # before the lockstep answer that follows it
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', SyntaxWarning)   # "should be created with queue_size"
            self.pub_odom = rospy.Publisher('odom', odom_msg, queue_size=None)
        self.pub_nav = rospy.Publisher('odometry', Odometry, queue_size=20)
        self.tf = tf2_ros.TransformBroadcaster()
        self.lockstep = LockstepAnswer()
        self.sub = rospy.Subscriber('joint_states', JointState, self._on_joints,
                                    queue_size=200, tcp_nodelay=True)

    @staticmethod
    def _start_pose(prm):
        given = [prm.x0, prm.y0, prm.yaw0]
        if any(v is None for v in given):
            path = prm.world or default_world_path()
            try:
                world_start = load_world(path).start
            except WorldFileError as e:
                rospy.logfatal('odom: no start pose: ~x0 ~y0 ~yaw0 not all set and %s', e)
                raise SystemExit(1)
            given = [w if g is None else g for g, w in zip(given, world_start)]
        pose = tuple(float(v) for v in given)
        if not all(math.isfinite(v) for v in pose):
            rospy.logfatal('odom: start pose %r is not three finite numbers', given)
            raise SystemExit(1)
        return pose

    # ------------------------------------------------------------- readings
    def _angles(self, msg):
        key = tuple(msg.name)
        idx = self._index.get(key)
        if idx is None:
            try:
                idx = tuple(key.index(j) for j in self.joints)
            except ValueError:
                idx = ()
            self._index[key] = idx
        if not idx or max(idx) >= len(msg.position):
            return None
        return msg.position[idx[0]], msg.position[idx[1]]

    def _skip(self, reason, detail=''):
        self._skips[reason] = self._skips.get(reason, 0) + 1
        if reason in ('duplicate', 'first'):
            return
        rospy.logwarn_throttle(2.0, 'odom: joint_states reading skipped (%s%s); its motion '
                               'is counted with the next good one', reason, detail)

    def _on_joints(self, msg):
        self._stats['readings'] += 1
        angles = self._angles(msg)
        if angles is None:
            self._skip('missing joint', ': want %s and %s, got names %s, %d positions'
                       % (self.joints + (list(msg.name), len(msg.position))))
            return
        stamp = msg.header.stamp
        up = self.odo.update(stamp.to_sec(), angles[0], angles[1])
        if not up.ok:
            self._skip(up.reason, ', stamp %.6f, dt %.6f' % (stamp.to_sec(), up.dt))
            if up.reason in ('implausible', 'clock reset'):
                rospy.logwarn('odom: %s wheel angle change at %.3f s: encoders re-anchored, '
                              'pose kept', up.reason, stamp.to_sec())
            if up.reason != 'first':    # the first reading is the start pose: published
                return
        else:
            self._note_dt(up.dt, stamp.to_sec())
        ns = stamp.to_nsec()
        answered = False
        if self.pub_every.due(ns):
            self._publish(stamp)
            answered = True
        if self.tf_every.due(ns):
            self._publish_tf(stamp)
            answered = True
        if answered:
            self.lockstep.answer(stamp)

    def _note_dt(self, dt, t):
        st = self._stats
        st['integrated'] += 1
        self._min_dt = dt if self._min_dt is None else min(self._min_dt, dt)
        if dt > 1.5 * self._min_dt:
            st['gaps'] += 1
        st['max_dt'] = max(st['max_dt'], dt)
        if self.stats_period <= 0:
            return
        if self._next_stats is None:
            self._next_stats = t + self.stats_period
        elif t >= self._next_stats:
            self._next_stats = t + self.stats_period
            rospy.loginfo('odom: %d readings, %d integrated, %d gaps (dt > 1.5 x %.4f s, '
                          'max %.4f s), skipped %s; pose (%.3f, %.3f, %.3f)',
                          st['readings'], st['integrated'], st['gaps'], self._min_dt,
                          st['max_dt'], self._skips or 'none', *self.odo.pose())

    # ------------------------------------------------------------- messages
    def _publish(self, stamp):
        odo = self.odo
        x, y, yaw = odo.pose()
        v, omega = self.vel.mean(odo)
        m = odom_msg()
        m.header.stamp = stamp
        m.header.frame_id = self.frame_id
        m.child_frame_id = self.child_frame_id
        m.position.x, m.position.y = x, y
        m.yaw = yaw
        m.vel_x, m.vel_y = v * math.cos(yaw), v * math.sin(yaw)
        m.w = omega
        self.pub_odom.publish(m)

        n = Odometry()
        n.header = m.header
        n.child_frame_id = self.child_frame_id
        n.pose.pose.position.x, n.pose.pose.position.y = x, y
        n.pose.pose.orientation.z = math.sin(0.5 * yaw)
        n.pose.pose.orientation.w = math.cos(0.5 * yaw)
        n.pose.covariance = pose_covariance(odo.distance, odo.rotation, **self.cov_args)
        n.twist.twist.linear.x = v
        n.twist.twist.angular.z = omega
        n.twist.covariance = self.twist_cov
        self.pub_nav.publish(n)

    def _publish_tf(self, stamp):
        x, y, yaw = self.odo.pose()
        t = TransformStamped()
        t.header.stamp = stamp
        t.header.frame_id = self.frame_id
        t.child_frame_id = self.child_frame_id
        t.transform.translation.x, t.transform.translation.y = x, y
        t.transform.rotation.z = math.sin(0.5 * yaw)
        t.transform.rotation.w = math.cos(0.5 * yaw)
        self.tf.sendTransform(t)


def main() -> None:
    rospy.init_node('odom')
    OdomNode()
    rospy.spin()
