"""control: trajectory-tracking control of the robot (the report's Control node).

Turns the planner's desired acceleration into wheel speeds with
:class:`progetto_esame.control.tracking.TrackingController`: the De Luca-Oriolo-Vendittelli
nonlinear tracking law on a reference integrated from ``planner_msg`` as
docs/interfaces.md fixes it (``stay_still`` stops the wheels at once and holds the
reference at the robot; ``theta_acc != 0`` turns in place, theta_acc integrated into
omega_d; otherwise (acc_x, acc_y) is the world-frame acceleration integrated into the
desired velocity and pose, heading along the velocity, omega_d = (ydd xd_dot - xdd
yd_dot) / (xd_dot^2 + yd_dot^2)).

What it adds to keep the reference feasible (see progetto_esame.control.tracking): the
reference runs at most at ``~v_ref_max`` and ``~omega_ref_max`` (0.9 of the output
limits, so the feedback has room to catch up), accelerates at most at
``~a_ref_max`` and ``~alpha_ref_max``, its heading follows the desired velocity's
direction through a filter (``~tau_heading``, ``~tau_omega_ff``: the planner's force
comes in 40 Hz steps); the commands change at most at ``~a_max`` and ``~alpha_max`` (no wheel
slip on command steps); a reference the robot lags behind by more than ``~max_lag``
(m) or ``~max_lag_yaw`` (rad) slows down and waits for it; v and omega are clipped to
``~v_max`` and ``~omega_max``.

The control runs once per ``my_robot/odom`` message (100 Hz by default), with the
planner's latest command held in between (it comes at ~40 Hz). The robot stops
with a warning when no planner message came for ``~planner_timeout`` s or no
odometry for ``~odom_timeout`` s (sim time); it stays still until the first
planner message. ``stay_still`` (as the contract says; ``~stay_still_ramp`` true
ramps instead) and a missing odometry stop the wheels at once; a stale planner
ramps them down at ``~a_max``, ``~alpha_max`` (within ~0.13 s: a stop at once from
full speed and turning makes the simulated wheels slip, ~0.1 deg of odometry yaw).

:ROS Publishers:
    ``my_robot/joint_left_controller/command``, ``my_robot/joint_right_controller/command``
    (std_msgs/Float64): wheel speeds (rad/s), omega_L,R = (2 v -+ D omega) / (2 rho)
    ``~desired_pose`` (geometry_msgs/PoseStamped, frame of the odometry): the reference
    (x_d, y_d, theta_d)
    ``~desired_twist`` (geometry_msgs/TwistStamped): feed-forward v_d (linear.x, m/s)
    and omega_d (angular.z, rad/s)
    ``~tracking_error`` (geometry_msgs/Vector3Stamped): e1 (x), e2 (y) in m, e3 (z) in
    rad: the reference in the robot frame
    ``~cmd_vel`` (geometry_msgs/TwistStamped): the commanded v (linear.x) and omega
    (angular.z) after saturation
    All four are stamped with the odometry message the step ran on, once per step
    (nothing while stopped).
:ROS Subscribers:
    ``my_robot/cmd_planner`` (progetto_esame/planner_msg), ``my_robot/odom``
    (progetto_esame/odom_msg)
:ROS Parameters:
    ``~rho`` (m), ``~D`` (m): default the URDF's (``~urdf``); ``~v_max`` (0.066 m/s),
    ``~omega_max`` (0.275 rad/s), ``~xi`` (0.7), ``~b`` (k2 = b = 10);
    ``~v_ref_max`` (0.0594 m/s), ``~omega_ref_max`` (0.2475 rad/s), ``~a_ref_max``
    (0.4 m/s^2), ``~alpha_ref_max`` (2.5 rad/s^2), ``~tau_heading`` (0.1 s),
    ``~tau_omega_ff`` (0.05 s), ``~a_max`` (0.5 m/s^2), ``~alpha_max`` (3 rad/s^2),
    ``~max_slew_dt`` (0.05 s), ``~stay_still_ramp`` (false), ``~max_lag``
    (0.03 m), ``~max_lag_yaw`` (0.35 rad), ``~max_dt`` (0.5 s);
    ``~planner_timeout`` (0.5 s), ``~odom_timeout`` (0.5 s).
"""
import dataclasses
import math
import threading

import rospy
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
from std_msgs.msg import Float64

from progetto_esame.common.robot_model import load_robot_model
from progetto_esame.control.tracking import STAY, ControlParams, TrackingController
from progetto_esame.msg import odom_msg, planner_msg


class ControlNode:
    """Wires the planner and odometry topics to a :class:`TrackingController`."""

    def __init__(self):
        gp = rospy.get_param
        model = load_robot_model(gp('~urdf', None))
        p = ControlParams(rho=model.wheel_radius, wheel_separation=model.wheel_separation)
        names = {'rho': 'rho', 'D': 'wheel_separation'}
        for f in dataclasses.fields(ControlParams):
            if f.name not in names.values():
                names[f.name] = f.name
        for param, attr in names.items():
            try:
                kind = bool if isinstance(getattr(p, attr), bool) else float
                setattr(p, attr, kind(gp('~' + param, getattr(p, attr))))
            except (TypeError, ValueError):
                rospy.logfatal('control: ~%s = %r is not a number', param, gp('~' + param))
                raise SystemExit(1)
        try:
            self.ctl = TrackingController(p)
        except ValueError as e:
            rospy.logfatal('control: bad parameters: %s', e)
            raise SystemExit(1)
        self.planner_timeout = float(gp('~planner_timeout', 0.5))
        self.odom_timeout = float(gp('~odom_timeout', 0.5))
        self.lock = threading.Lock()
        self.last_planner = None        # receive time (sim s) of the last planner message
        self.last_odom = None           # receive time (sim s) of the last odometry
        self.frame_id = 'odom'
        self.stale = False
        self.moving = False
        rospy.loginfo('control: v_max %.3f m/s, omega_max %.3f rad/s, xi %.2f, b %.1f, '
                      'reference caps %.4f m/s %.4f rad/s, rho %.4f, D %.4f',
                      p.v_max, p.omega_max, p.xi, p.b, p.v_ref_max, p.omega_ref_max,
                      p.rho, p.wheel_separation)

        self.pub_left = rospy.Publisher('my_robot/joint_left_controller/command', Float64,
                                        queue_size=5)
        self.pub_right = rospy.Publisher('my_robot/joint_right_controller/command', Float64,
                                         queue_size=5)
        self.pub_pose = rospy.Publisher('~desired_pose', PoseStamped, queue_size=20)
        self.pub_twist = rospy.Publisher('~desired_twist', TwistStamped, queue_size=20)
        self.pub_err = rospy.Publisher('~tracking_error', Vector3Stamped, queue_size=20)
        self.pub_cmd = rospy.Publisher('~cmd_vel', TwistStamped, queue_size=20)
        rospy.Subscriber('my_robot/cmd_planner', planner_msg, self._on_planner, queue_size=10)
        # queue 1: after a stall (a loaded machine) act on the newest pose, not on a backlog
        rospy.Subscriber('my_robot/odom', odom_msg, self._on_odom, queue_size=1,
                         tcp_nodelay=True)
        self.timer = rospy.Timer(rospy.Duration(0.1), self._watchdog)

    # ------------------------------------------------------------- callbacks
    def _on_planner(self, msg):
        with self.lock:
            if not self.ctl.set_command(msg.acc_x, msg.acc_y, msg.theta_acc, msg.stay_still):
                rospy.logwarn_throttle(2.0, 'control: planner message ignored, not finite: '
                                       'acc (%r, %r) theta_acc %r', msg.acc_x, msg.acc_y,
                                       msg.theta_acc)
                return
            first = self.last_planner is None
            self.last_planner = rospy.get_time()
            if self.stale or first:
                rospy.loginfo('control: planner messages %s', 'back' if self.stale else 'arrive')
                self.stale = False
            if msg.stay_still and self.moving and not self.ctl.p.stay_still_ramp:
                self._send_wheels(0.0, 0.0)       # stop at once, not at the next odometry

    def _on_odom(self, msg):
        pose = (msg.position.x, msg.position.y, msg.yaw)
        t = msg.header.stamp.to_sec()
        if not all(math.isfinite(v) for v in pose + (t,)):
            rospy.logwarn_throttle(2.0, 'control: odometry ignored, not finite: %r at %r',
                                   pose, t)
            return
        with self.lock:
            now = rospy.get_time()
            self.last_odom = now
            self.frame_id = msg.header.frame_id or 'odom'
            if (self.last_planner is not None and not self.stale
                    and now - self.last_planner > self.planner_timeout):
                self.stale = True
                self.ctl.halt(soft=True)
                rospy.logwarn('control: no planner message for %.2f s (> ~planner_timeout '
                              '%.2f s): stopping the robot', now - self.last_planner,
                              self.planner_timeout)
            out = self.ctl.update(t, pose)
            self._send_wheels(out.wheel_left, out.wheel_right)
            if out.mode != STAY:
                self._publish_eval(msg.header.stamp, out)

    def _watchdog(self, _event):
        with self.lock:
            now = rospy.get_time()
            if self.last_odom is None or now - self.last_odom <= self.odom_timeout:
                return
            if self.moving or self.ctl.mode != STAY:
                rospy.logwarn_throttle(5.0, 'control: no odometry for %.2f s (> ~odom_timeout '
                                       '%.2f s): stopping the robot', now - self.last_odom,
                                       self.odom_timeout)
                self.ctl.halt()
                self._send_wheels(0.0, 0.0)

    # ------------------------------------------------------------- messages
    def _send_wheels(self, left, right):
        self.pub_left.publish(Float64(left))
        self.pub_right.publish(Float64(right))
        self.moving = left != 0.0 or right != 0.0

    def _publish_eval(self, stamp, out):
        ps = PoseStamped()
        ps.header.stamp, ps.header.frame_id = stamp, self.frame_id
        ps.pose.position.x, ps.pose.position.y = out.ref[0], out.ref[1]
        ps.pose.orientation.z = math.sin(0.5 * out.ref[2])
        ps.pose.orientation.w = math.cos(0.5 * out.ref[2])
        self.pub_pose.publish(ps)
        tw = TwistStamped()
        tw.header.stamp, tw.header.frame_id = stamp, 'base_link'
        tw.twist.linear.x, tw.twist.angular.z = out.v_d, out.omega_d
        self.pub_twist.publish(tw)
        er = Vector3Stamped()
        er.header.stamp, er.header.frame_id = stamp, 'base_link'
        er.vector.x, er.vector.y, er.vector.z = out.error
        self.pub_err.publish(er)
        cmd = TwistStamped()
        cmd.header.stamp, cmd.header.frame_id = stamp, 'base_link'
        cmd.twist.linear.x, cmd.twist.angular.z = out.v, out.omega
        self.pub_cmd.publish(cmd)


def main():
    rospy.init_node('control')
    ControlNode()
    rospy.spin()
