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

The control runs once per ``odom`` message (100 Hz by default), with the
planner's latest command held in between (it comes at ~40 Hz). The robot stops
with a warning when no planner message came for ``~planner_timeout`` s or no
odometry for ``~odom_timeout`` s (sim time); it stays still until the first
planner message. ``stay_still`` (as the contract says; ``~stay_still_ramp`` true
ramps instead) and a missing odometry stop the wheels at once; a stale planner
ramps them down at ``~a_max``, ``~alpha_max`` (within ~0.13 s: a stop at once from
full speed and turning makes the simulated wheels slip, ~0.1 deg of odometry yaw).

Lockstep: after the wheel commands of an odometry step, ``wheel_speeds``
(sensor_msgs/JointState, stamped with the odometry message, velocity = the two
commands in rad/s: the simulator applies and counts it as one message, so command
and answer cannot cross) and ``~lockstep`` (std_msgs/Time, the protocol) answer the
odometry message's stamp. ``stay_still`` then stops the wheels at the next odometry
step (<= 10 ms), at a sim instant that does not depend on the CPU
(``~stop_on_stay_still_message`` true: when the planner message comes).

Topics are relative to the node's namespace (launch/control.launch remaps them to
the report's ``/my_robot/...`` names).

:ROS Publishers:
    ``joint_left_controller/command``, ``joint_right_controller/command``
    (std_msgs/Float64): wheel speeds (rad/s), omega_L,R = (2 v -+ D omega) / (2 rho)
    ``wheel_speeds`` (sensor_msgs/JointState): the same two, stamped (the lockstep)
    ``~lockstep`` (std_msgs/Time): the odometry stamp answered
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
    ``cmd_planner`` (progetto_esame/planner_msg), ``odom`` (progetto_esame/odom_msg)
:ROS Parameters:
    ``~rho`` (m), ``~D`` (m): default the URDF's (``~urdf``); ``~v_max`` (0.066 m/s),
    ``~omega_max`` (0.275 rad/s), ``~xi`` (0.7), ``~b`` (k2 = b = 10);
    ``~v_ref_max`` (0.0594 m/s), ``~omega_ref_max`` (0.2475 rad/s), ``~a_ref_max``
    (0.4 m/s^2), ``~alpha_ref_max`` (2.5 rad/s^2), ``~tau_heading`` (0.1 s),
    ``~tau_omega_ff`` (0.05 s), ``~a_max`` (0.5 m/s^2), ``~alpha_max`` (3 rad/s^2),
    ``~max_slew_dt`` (0.05 s), ``~stay_still_ramp`` (false), ``~max_lag``
    (0.03 m), ``~max_lag_yaw`` (0.35 rad), ``~max_dt`` (0.5 s);
    ``~planner_timeout`` (0.5 s), ``~odom_timeout`` (0.5 s); node parameters
    progetto_esame.control.params.ControlNodeParams (frames, watchdog rate, ...).
"""
import math
import threading
import warnings

import rospy
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from progetto_esame.common.params import MISSING, ParamError, fill_params
from progetto_esame.common.robot_model import load_robot_model
from progetto_esame.control.params import ControlNodeParams
from progetto_esame.control.tracking import STAY, ControlParams, TrackingController
from progetto_esame.msg import odom_msg, planner_msg, planner_stamped
from progetto_esame.nodes.common import LockstepAnswer, private_lookup, read_params
from progetto_esame.sim.stamped import StampedStream


def _sync_publisher(topic, msg_type, **kw):
    """A publisher that writes in the calling thread (queue_size=None): the wheel
    commands are on the wire before the lockstep answer that follows them."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', SyntaxWarning)   # "should be created with queue_size"
        return rospy.Publisher(topic, msg_type, queue_size=None, **kw)


def read_control_params(urdf):
    """The law's :class:`ControlParams` from the private parameters (``~D`` is the
    wheel separation; rho and D default to the URDF's); fatal log and exit on a bad one."""
    model = load_robot_model(urdf or None)

    def lookup(name):
        return private_lookup('D' if name == 'wheel_separation' else name)
    try:
        p = fill_params(ControlParams, lookup, validate=False)
        if lookup('rho') is MISSING:
            p.rho = model.wheel_radius
        if lookup('wheel_separation') is MISSING:
            p.wheel_separation = model.wheel_separation
        p.check()
    except (ParamError, ValueError) as e:
        rospy.logfatal('control: bad parameter: %s', e)
        raise SystemExit(1)
    return p


class ControlNode:
    """Wires the planner and odometry topics to a :class:`TrackingController`."""

    def __init__(self):
        prm = read_params(ControlNodeParams, 'control')
        self.prm = prm
        p = read_control_params(prm.urdf)
        self.ctl = TrackingController(p)
        self.planner_timeout = prm.planner_timeout
        self.odom_timeout = prm.odom_timeout
        self.lock = threading.Lock()
        self.last_planner = None        # receive time (sim s) of the last planner message
        self.last_odom = None           # receive time (sim s) of the last odometry
        self.frame_id = 'odom'
        self.stale = False
        self.moving = False
        self._now = None                # the odometry stamp (s) in use (stamped commands)
        rospy.loginfo('control: v_max %.3f m/s, omega_max %.3f rad/s, xi %.2f, b %.1f, '
                      'reference caps %.4f m/s %.4f rad/s, rho %.4f, D %.4f',
                      p.v_max, p.omega_max, p.xi, p.b, p.v_ref_max, p.omega_ref_max,
                      p.rho, p.wheel_separation)

        self.pub_left = _sync_publisher('joint_left_controller/command', Float64)
        self.pub_right = _sync_publisher('joint_right_controller/command', Float64)
        self.pub_wheels = _sync_publisher('wheel_speeds', JointState)
        self._wheels = JointState()
        self._wheels.name = ['joint_left_wheel', 'joint_right_wheel']
        self.lockstep = LockstepAnswer()
        self.pub_pose = rospy.Publisher('~desired_pose', PoseStamped, queue_size=20)
        self.pub_twist = rospy.Publisher('~desired_twist', TwistStamped, queue_size=20)
        self.pub_err = rospy.Publisher('~tracking_error', Vector3Stamped, queue_size=20)
        self.pub_cmd = rospy.Publisher('~cmd_vel', TwistStamped, queue_size=20)
        # the planner's stamped commands by stamp (~planner_latency > 0)
        self.stamped = StampedStream()
        self._applied_ns = None          # stamp of the stamped command applied last
        self._latency_ns = max(1, int(round(prm.planner_latency * 1e9)))
        self.sub_stamped = None
        if prm.planner_stamped:
            self.sub_stamped = rospy.Subscriber('cmd_stamped', planner_stamped, self._on_stamped,
                                                queue_size=100, tcp_nodelay=True)
        else:
            rospy.Subscriber('cmd_planner', planner_msg, self._on_planner, queue_size=10)
        # queue 1: after a stall (a loaded machine) act on the newest pose, not on a backlog
        rospy.Subscriber('odom', odom_msg, self._on_odom, queue_size=prm.queue,
                         tcp_nodelay=True)
        self.timer = rospy.Timer(rospy.Duration(1.0 / prm.watchdog_rate), self._watchdog)

    # ------------------------------------------------------------- callbacks
    def _on_stamped(self, msg):
        cmd = planner_msg(acc_x=msg.acc_x, acc_y=msg.acc_y, theta_acc=msg.theta_acc,
                          stay_still=msg.stay_still)
        self.stamped.add(msg.header.stamp.to_nsec(), cmd, msg.period.to_nsec())

    def _stamped_due(self, t_ns):
        """The planner's stamped command due at the odometry stamp ``t_ns`` (the newest
        stamped at least ~planner_latency before t), once the control knows
        it has it (waiting for it: under the lockstep it was published before this
        odometry step); None when it was applied already or there is none."""
        target = t_ns - self._latency_ns
        if target < 0:
            return None
        connected = self.sub_stamped.get_num_connections() > 0
        if connected or self.stamped.received == 0:
            was_gone = self.stamped.gone
            if not self.stamped.wait_complete(target, self.prm.planner_wait, rospy.is_shutdown):
                if not was_gone and not rospy.is_shutdown():
                    rospy.logwarn('control: no stamped planner command up to %.3f s within '
                                  '%.1f s wall (~planner_wait): not waited for until the next',
                                  target * 1e-9, self.prm.planner_wait)
        due = self.stamped.at(target)
        if due is None or (self._applied_ns is not None and due[0] <= self._applied_ns):
            return None
        self._applied_ns = due[0]
        return due[1]

    def _on_planner(self, msg):
        with self.lock:
            self._apply_planner(msg)

    def _apply_planner(self, msg):
        """A planner command into the law (the lock held)."""
        if not self.ctl.set_command(msg.acc_x, msg.acc_y, msg.theta_acc, msg.stay_still):
            rospy.logwarn_throttle(2.0, 'control: planner message ignored, not finite: '
                                   'acc (%r, %r) theta_acc %r', msg.acc_x, msg.acc_y,
                                   msg.theta_acc)
            return
        first = self.last_planner is None
        self.last_planner = self._now if self.sub_stamped is not None else rospy.get_time()
        if self.stale or first:
            rospy.loginfo('control: planner messages %s', 'back' if self.stale else 'arrive')
            self.stale = False
        if (msg.stay_still and self.moving and not self.ctl.p.stay_still_ramp
                and self.prm.stop_on_stay_still_message):
            self._send_wheels(0.0, 0.0, rospy.Time.now())   # at once, not at the next odometry

    def _on_odom(self, msg):
        pose = (msg.position.x, msg.position.y, msg.yaw)
        t = msg.header.stamp.to_sec()
        if not all(math.isfinite(v) for v in pose + (t,)):
            rospy.logwarn_throttle(2.0, 'control: odometry ignored, not finite: %r at %r',
                                   pose, t)
            self.lockstep.answer(msg.header.stamp)   # answered: nothing to do for it
            return
        due = (self._stamped_due(msg.header.stamp.to_nsec()) if self.sub_stamped is not None
               else None)
        with self.lock:
            if self.sub_stamped is not None:
                # by stamps only: the same on any machine
                self._now = t
                if due is not None:
                    self._apply_planner(due)
                now = t
            else:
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
            self._send_wheels(out.wheel_left, out.wheel_right, msg.header.stamp)
            self.lockstep.answer(msg.header.stamp)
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
                self._send_wheels(0.0, 0.0, rospy.Time.now())   # stamped: the bridge applies it

    # ------------------------------------------------------------- messages
    def _send_wheels(self, left, right, stamp=None):
        """The two wheel commands, and with ``stamp`` (the odometry step they answer, or
        now for a stop) the stamped pair the simulator applies (it then ignores the
        unstamped ones)."""
        self.pub_left.publish(Float64(left))
        self.pub_right.publish(Float64(right))
        if stamp is not None:
            w = self._wheels
            w.header.stamp = stamp
            w.velocity = [left, right]
            self.pub_wheels.publish(w)
        self.moving = left != 0.0 or right != 0.0

    def _publish_eval(self, stamp, out):
        ps = PoseStamped()
        ps.header.stamp, ps.header.frame_id = stamp, self.frame_id
        ps.pose.position.x, ps.pose.position.y = out.ref[0], out.ref[1]
        ps.pose.orientation.z = math.sin(0.5 * out.ref[2])
        ps.pose.orientation.w = math.cos(0.5 * out.ref[2])
        self.pub_pose.publish(ps)
        tw = TwistStamped()
        tw.header.stamp, tw.header.frame_id = stamp, self.prm.base_frame
        tw.twist.linear.x, tw.twist.angular.z = out.v_d, out.omega_d
        self.pub_twist.publish(tw)
        er = Vector3Stamped()
        er.header.stamp, er.header.frame_id = stamp, self.prm.base_frame
        er.vector.x, er.vector.y, er.vector.z = out.error
        self.pub_err.publish(er)
        cmd = TwistStamped()
        cmd.header.stamp, cmd.header.frame_id = stamp, self.prm.base_frame
        cmd.twist.linear.x, cmd.twist.angular.z = out.v, out.omega
        self.pub_cmd.publish(cmd)


def main() -> None:
    rospy.init_node('control')
    ControlNode()
    rospy.spin()
