"""sim_bridge: the pybullet simulator as a ROS node (what gazebo_ros did in the report).

Steps the physics at a fixed ``dt`` and owns the simulated clock: every message is
stamped with the simulated time it computed, and ``/clock`` is published so the
rest of the graph runs on ``/use_sim_time``. The loop is paced with wall-clock
sleeps (never rospy.Rate: that would wait on the /clock this node publishes).

:ROS Publishers:
    ``/clock`` (rosgraph_msgs/Clock), at ``~clock_rate`` in sim time
    ``my_robot/joint_states`` (sensor_msgs/JointState): wheel encoder angles (rad,
    slip noise included) and speeds (rad/s), at ``~joint_states_rate``; the same at
    ``~joint_states_display_rate`` on ``my_robot/joint_states_display`` (for
    robot_state_publisher, which only draws the wheels)
    ``my_robot/laser/scan`` (sensor_msgs/LaserScan), frame ``laser``; no return is inf
    ``my_robot/camera1/image_raw`` (sensor_msgs/Image, rgb8) and
    ``my_robot/camera1/camera_info``, frame ``camera_optical``; rendered only while
    somebody subscribes, in a child process (``~camera_process``) beside the physics,
    and published at most ``~camera_latency`` s of sim time after the instant it
    shows (its stamp)
    ``my_robot/ground_truth`` (nav_msgs/Odometry): the true base_link pose in frame
    ``world`` (evaluation only; twist in the child frame)
    ``my_robot/collisions`` (std_msgs/UInt32, latched): contacts of the robot with a
    wall or obstacle so far
:ROS Subscribers:
    ``my_robot/joint_left_controller/command``, ``my_robot/joint_right_controller/command``
    (std_msgs/Float64): wheel speed targets (rad/s)
:ROS Parameters:
    ``~world`` (path of the world yaml, default the report's), ``~urdf``,
    ``~x0 ~y0 ~yaw0`` (start pose, default the world's), ``~gui``,
    ``~real_time_factor`` (1 = locked to real time, 0 = as fast as possible),
    ``~dt``, ``~solver_iterations``, rates ``~clock_rate ~joint_states_rate
    ~joint_states_display_rate ~laser_rate ~camera_rate ~ground_truth_rate`` (Hz,
    sim time; ground truth is computed only while subscribed), camera
    ``~camera_width ~camera_height ~camera_hfov ~renderer ~camera_process
    ~camera_latency``, laser
    ``~laser_noise_stddev``, wheels ``~wheel_max_torque ~max_wheel_speed``, slip
    noise ``~wheel_slip_stddev ~wheel_slip_bias_stddev ~seed``; lockstep
    ``~sync_topics`` (stamped topics the bridge may not run ahead of, e.g. the
    odometry: each a name, held to ``~sync_max_lag`` s of sim time, or
    ``{topic: NAME, max_lag: S}``; a topic silent for ``~sync_timeout`` wall seconds,
    or not heard yet, is not waited for; empty: free running).
"""
import math
import struct
import threading
import time
import warnings

import rospy
import tf2_ros
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState, LaserScan
from std_msgs.msg import Float64, UInt32

from progetto_esame.nodes.common import world_from_param
from progetto_esame.sim.camera_worker import CameraWorker
from progetto_esame.sim.simulation import SimConfig, Simulation, default_urdf_path


class _Every:
    """Fires at a fixed period of simulated time, with no drift (period 0 = never)."""

    def __init__(self, rate_hz):
        self.period = 1.0 / rate_hz if rate_hz and rate_hz > 0 else None
        self.next = 0.0

    def due(self, t):
        if self.period is None or t + 1e-9 < self.next:
            return False
        self.next += self.period
        if self.next <= t:              # skip missed ticks after a long pause
            self.next = t + self.period
        return True


def _sync_publisher(topic, msg_type):
    """A synchronous publisher (rospy's queue_size=None): publish() writes to the
    subscribers' sockets in the calling thread. rospy's queued publishers hand every
    message to one thread per subscriber and yield the GIL each time: at the bridge's
    1000 Hz that costs 3-4x the CPU. A slow subscriber then holds the simulation back
    rather than missing data, which suits a simulator."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', SyntaxWarning)   # "should be created with queue_size"
        return rospy.Publisher(topic, msg_type, queue_size=None)


class _SyncTopic:
    """Header stamp of the latest message on a topic, read from the raw bytes (no
    deserialisation: any message whose first field is a std_msgs/Header)."""

    def __init__(self, topic, max_lag):
        self.topic = topic
        self.max_lag = max_lag     # sim seconds the bridge may run ahead of it
        self.waits = 0             # simulation steps held for it
        self.stamp = None          # sim seconds
        self.wall = None           # wall time it arrived
        self.sub = rospy.Subscriber(topic, rospy.AnyMsg, self._cb, queue_size=1)

    def _cb(self, msg):
        buf = msg._buff
        if len(buf) >= 12:
            secs, nsecs = struct.unpack_from('<II', buf, 4)
            self.stamp = secs + nsecs * 1e-9
            self.wall = time.monotonic()


def parse_sync_topics(entries, default_lag):
    """The ~sync_topics param as ``[(topic, max_lag_s)]``: each entry a name (held to
    ``default_lag`` s) or ``{topic: NAME, max_lag: S}``; ValueError says what is wrong."""
    if not isinstance(entries, (list, tuple)):
        raise ValueError('~sync_topics must be a list, got %r' % (entries,))
    out = []
    for e in entries:
        if isinstance(e, str) and e:
            topic, lag = e, default_lag
        elif isinstance(e, dict) and isinstance(e.get('topic'), str) and e['topic'] \
                and set(e) <= {'topic', 'max_lag'}:
            topic, lag = e['topic'], e.get('max_lag', default_lag)
        else:
            raise ValueError('~sync_topics entry %r is neither a topic name nor '
                             '{topic: NAME, max_lag: S}' % (e,))
        if isinstance(lag, bool) or not isinstance(lag, (int, float)) \
                or not (math.isfinite(lag) and lag > 0.0):
            raise ValueError('~sync_topics %s: max_lag %r is not a positive number of '
                             'seconds' % (topic, lag))
        out.append((topic, float(lag)))
    return out


class SimBridge:
    """Owns the :class:`Simulation`, publishes its sensors and applies wheel commands."""

    def __init__(self):
        gp = rospy.get_param
        self.world, world_path = world_from_param('sim_bridge')
        x0, y0, yaw0 = self.world.start
        start = (float(gp('~x0', x0)), float(gp('~y0', y0)), float(gp('~yaw0', yaw0)))
        if not self.world.inside(start[0], start[1]):
            rospy.logfatal('sim_bridge: start pose (%.2f, %.2f) is outside world %s',
                           start[0], start[1], world_path)
            raise SystemExit(1)
        cfg = SimConfig()
        for name in ('dt', 'laser_noise_stddev', 'camera_hfov', 'wheel_max_torque',
                     'wheel_slip_stddev', 'wheel_slip_bias_stddev'):
            setattr(cfg, name, float(gp('~' + name, getattr(cfg, name))))
        for name in ('camera_width', 'camera_height', 'seed'):
            setattr(cfg, name, int(gp('~' + name, getattr(cfg, name))))
        cfg.renderer = str(gp('~renderer', cfg.renderer))
        self.cfg = cfg
        self.rtf_target = float(gp('~real_time_factor', 1.0))
        self.max_wheel_speed = float(gp('~max_wheel_speed', 30.0))
        self.gui = bool(gp('~gui', False))
        self.sim = Simulation(self.world, gp('~urdf', default_urdf_path()), cfg,
                              gui=self.gui, start_pose=start)
        # the camera renders in a child process, in parallel with the physics; a frame
        # is published when ready, at most ~camera_latency (sim s) after it was taken
        self.camera_worker = None
        self._cam_stamp = None
        self._cam_t = 0.0
        self.camera_latency = float(gp('~camera_latency', 0.1))
        if bool(gp('~camera_process', True)) and not self.gui:
            try:
                self.camera_worker = CameraWorker(self.world, cfg)
            except (RuntimeError, OSError) as e:
                rospy.logwarn('sim_bridge: no camera process (%s): rendering in this one', e)
        self.sim.p.setPhysicsEngineParameter(
            numSolverIterations=int(gp('~solver_iterations', 50)), physicsClientId=self.sim.cid)
        self.dt_ns = int(round(cfg.dt * 1e9))
        self.timers = {k: _Every(float(gp('~%s_rate' % k, d))) for k, d in (
            ('clock', 100.0), ('joint_states', 1000.0), ('joint_states_display', 20.0),
            ('laser', 40.0), ('camera', 30.0), ('ground_truth', 100.0))}
        rospy.loginfo('sim_bridge: world %s (%s), start (%.2f, %.2f, %.2f), renderer %s, '
                      'rates %s, real_time_factor %s', self.world.name, world_path,
                      start[0], start[1], start[2], self.sim.renderer_name,
                      {k: (1.0 / v.period if v.period else 0) for k, v in self.timers.items()},
                      self.rtf_target or 'max')

        self.pub_clock = _sync_publisher('/clock', Clock)
        self.pub_js = _sync_publisher('my_robot/joint_states', JointState)
        self.pub_js_display = _sync_publisher('my_robot/joint_states_display', JointState)
        self._js = JointState()
        self._js.name = ['joint_left_wheel', 'joint_right_wheel']
        self.pub_scan = _sync_publisher('my_robot/laser/scan', LaserScan)
        self.pub_img = _sync_publisher('my_robot/camera1/image_raw', Image)
        self.pub_info = _sync_publisher('my_robot/camera1/camera_info', CameraInfo)
        self.pub_gt = _sync_publisher('my_robot/ground_truth', Odometry)
        self.pub_contacts = rospy.Publisher('my_robot/collisions', UInt32, queue_size=1,
                                            latch=True)
        self.pub_contacts.publish(UInt32(0))
        self._reported_contacts = 0
        self._cmd_lock = threading.Lock()
        self._cmd = [0.0, 0.0]
        self._cmd_dirty = True
        rospy.Subscriber('my_robot/joint_left_controller/command', Float64,
                         self._on_command, callback_args=0, queue_size=10)
        rospy.Subscriber('my_robot/joint_right_controller/command', Float64,
                         self._on_command, callback_args=1, queue_size=10)
        if bool(gp('~publish_world_frame', True)):
            # the mission anchors map (and odom at start) to the world frame
            self._static = tf2_ros.StaticTransformBroadcaster()
            t = TransformStamped()
            t.header.frame_id, t.child_frame_id = 'world', 'map'
            t.transform.rotation.w = 1.0
            self._static.sendTransform(t)
        # lockstep: do not run ahead of the nodes that close the control loop
        self.sync_max_lag = float(gp('~sync_max_lag', 0.02))
        try:
            self.sync = [_SyncTopic(topic, lag) for topic, lag in
                         parse_sync_topics(gp('~sync_topics', []) or [], self.sync_max_lag)]
        except ValueError as e:
            rospy.logfatal('sim_bridge: %s', e)
            raise SystemExit(1)
        self.sync_timeout = float(gp('~sync_timeout', 1.0))
        self._scan_template = self._make_scan_template()
        self._info = self._make_camera_info()

    # ------------------------------------------------------------- callbacks
    def _on_command(self, msg, wheel):
        w = msg.data
        side = ('left', 'right')[wheel]
        if not math.isfinite(w):
            rospy.logwarn_throttle(1.0, 'sim_bridge: refused %s wheel command %r (not finite); '
                                   'keeping %.3f rad/s', side, w, self._cmd[wheel])
            return
        if abs(w) > self.max_wheel_speed:
            rospy.logwarn_throttle(1.0, 'sim_bridge: refused %s wheel command %.3f rad/s (beyond '
                                   '~max_wheel_speed %.1f); keeping %.3f rad/s', side, w,
                                   self.max_wheel_speed, self._cmd[wheel])
            return
        with self._cmd_lock:
            self._cmd[wheel] = float(w)
            self._cmd_dirty = True

    # -------------------------------------------------------------- messages
    def _stamp(self):
        ns = self.sim.steps * self.dt_ns
        return rospy.Time(ns // 1000000000, ns % 1000000000)

    def _make_scan_template(self):
        c = self.cfg
        m = LaserScan()
        m.header.frame_id = 'laser'
        m.angle_min, m.angle_max = c.laser_angle_min, c.laser_angle_max
        m.angle_increment = (c.laser_angle_max - c.laser_angle_min) / (c.laser_samples - 1)
        rate = 1.0 / self.timers['laser'].period if self.timers['laser'].period else 40.0
        m.scan_time = 1.0 / rate
        m.time_increment = 0.0  # all rays of a sweep are cast at one instant
        m.range_min, m.range_max = c.laser_range_min, c.laser_range_max
        return m

    def _make_camera_info(self):
        fx, fy, cx, cy = self.sim.camera_intrinsics()
        m = CameraInfo()
        m.header.frame_id = 'camera_optical'
        m.width, m.height = self.cfg.camera_width, self.cfg.camera_height
        m.distortion_model = 'plumb_bob'
        m.D = [0.0] * 5
        m.K = [fx, 0, cx, 0, fy, cy, 0, 0, 1]
        m.R = [1, 0, 0, 0, 1, 0, 0, 0, 1]
        m.P = [fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0]
        return m

    def publish_joint_states(self, stamp):
        pos, vel = self.sim.wheel_states()
        m = self._js
        m.header.stamp = stamp
        m.position = [float(pos[0]), float(pos[1])]
        m.velocity = [float(vel[0]), float(vel[1])]
        self.pub_js.publish(m)

    def publish_joint_states_display(self, stamp):
        """The same readings at a display rate, for robot_state_publisher: it only
        needs them to draw the wheels, and 1000 Hz would cost it and the bridge
        ~50 ms of CPU per simulated second."""
        if self.pub_js_display.get_num_connections():
            self._js.header.stamp = stamp
            self.pub_js_display.publish(self._js)

    def publish_scan(self, stamp):
        m = self._scan_template
        m.header.stamp = stamp
        m.ranges = self.sim.scan().tolist()
        self.pub_scan.publish(m)

    def publish_camera(self, stamp):
        """Camera tick: a frame of the current pose, rendered here or by the worker."""
        if self._cam_stamp is not None:          # the previous frame is still out
            self._collect_frame()
        if self.pub_img.get_num_connections() == 0 and not self.gui:
            return  # rendering costs ~50 ms a frame: only for somebody who listens
        if self.camera_worker is None:
            self._publish_image(self.sim.camera_image(), stamp)
            return
        self.camera_worker.request(*self.sim.camera_view())
        self._cam_stamp, self._cam_t = stamp, self.sim.time

    def _collect_frame(self):
        """Publishes the worker's frame, stamped when it was taken (waits if needed)."""
        try:
            img = self.camera_worker.result()
        except RuntimeError as e:
            rospy.logerr('sim_bridge: %s; rendering the camera in this process from now on', e)
            self.camera_worker.close()
            self.camera_worker = None
            img = None
        if img is not None:
            self._publish_image(img, self._cam_stamp)
        self._cam_stamp = None

    def _publish_image(self, img, stamp):
        m = Image()
        m.header.stamp = stamp
        m.header.frame_id = 'camera_optical'
        m.height, m.width = img.shape[:2]
        m.encoding = 'rgb8'
        m.step = m.width * 3
        m.data = img.tobytes()
        self.pub_img.publish(m)
        self._info.header.stamp = stamp
        self.pub_info.publish(self._info)

    def publish_ground_truth(self, stamp):
        if not self.pub_gt.get_num_connections():
            return
        (x, y, yaw), (vx, vy, wz) = self.sim.true_pose()
        m = Odometry()
        m.header.stamp = stamp
        m.header.frame_id = 'world'
        m.child_frame_id = 'base_link'
        m.pose.pose.position.x, m.pose.pose.position.y = x, y
        m.pose.pose.orientation.z = math.sin(yaw / 2.0)
        m.pose.pose.orientation.w = math.cos(yaw / 2.0)
        m.twist.twist.linear.x, m.twist.twist.linear.y = vx, vy
        m.twist.twist.angular.z = wz
        self.pub_gt.publish(m)

    # ------------------------------------------------------------------ loop
    def run(self):
        """Steps and publishes until shutdown, paced to ``~real_time_factor``."""
        sim, timers = self.sim, self.timers
        wall0, sim0 = time.monotonic(), sim.time
        log_wall, log_sim = wall0, sim0
        while not rospy.is_shutdown():
            if self._cmd_dirty:
                with self._cmd_lock:
                    sim.apply_wheel_speeds(*self._cmd)
                    self._cmd_dirty = False
            sim.step()
            t = sim.time
            stamp = None
            if timers['clock'].due(t):
                stamp = self._stamp()
                self.pub_clock.publish(Clock(clock=stamp))
            for name, publish in (('joint_states', self.publish_joint_states),
                                  ('joint_states_display', self.publish_joint_states_display),
                                  ('ground_truth', self.publish_ground_truth),
                                  ('laser', self.publish_scan),
                                  ('camera', self.publish_camera)):
                if timers[name].due(t):
                    publish(stamp or self._stamp())
            if self._cam_stamp is not None and (
                    t - self._cam_t >= self.camera_latency - 1e-9 or self.camera_worker.ready()):
                self._collect_frame()
            if sim.contact_count != self._reported_contacts:
                self._reported_contacts = sim.contact_count
                self.pub_contacts.publish(UInt32(sim.contact_count))
                rospy.logwarn('sim_bridge: contact #%d of the robot with %s at t = %.2f s',
                              sim.contact_count, sim.last_contact, t)
            if self.sync:
                self._wait_for_sync(t)
            now = time.monotonic()
            if self.rtf_target > 0:
                ahead = wall0 + (t - sim0) / self.rtf_target - now
                if ahead > 0.002:
                    time.sleep(ahead)
                elif ahead < -1.0:       # far behind (a slow frame): do not rush to catch up
                    wall0, sim0 = now, t
            if now - log_wall >= 10.0:
                rospy.loginfo('sim_bridge: sim time %.1f s, real-time factor %.2f%s',
                              t, (t - log_sim) / (now - log_wall),
                              ', waited for %s' % ', '.join(
                                  '%s %d times' % (s.topic, s.waits) for s in self.sync)
                              if self.sync else '')
                log_wall, log_sim = now, t

    def _wait_for_sync(self, t):
        """Holds the simulation while a ~sync_topics publisher lags more than its
        max_lag of sim time behind it, so a loaded machine runs the whole loop
        slower instead of letting the nodes act on stale data. A topic silent for
        ~sync_timeout wall seconds is not waited for (a node that stopped or died)."""
        counted = set()
        while not rospy.is_shutdown():
            now = time.monotonic()
            late = [s for s in self.sync if s.stamp is not None
                    and t - s.stamp > s.max_lag and now - s.wall < self.sync_timeout]
            if not late:
                break
            for s in late:
                if s.topic not in counted:
                    counted.add(s.topic)
                    s.waits += 1
            time.sleep(0.0002)

    def close(self):
        if self.camera_worker is not None:
            self.camera_worker.close()
        self.sim.close()


def main():
    rospy.init_node('sim_bridge')
    bridge = SimBridge()
    try:
        bridge.run()
    finally:
        bridge.close()
