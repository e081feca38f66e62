"""sim_bridge: the pybullet simulator as a ROS node (what gazebo_ros did in the report).

Steps the physics at a fixed ``dt`` and owns the simulated clock: every message is
stamped with the simulated time it computed, and ``/clock`` is published so the
rest of the graph runs on ``/use_sim_time``. The loop is paced with wall-clock
sleeps (never rospy.Rate: that would wait on the /clock this node publishes).

Topics are relative to the node's namespace; launch/sim.launch remaps them to the
report's ``/my_robot/...`` names.

:ROS Publishers:
    ``/clock`` (rosgraph_msgs/Clock), at ``~clock_rate`` in sim time
    ``joint_states`` (sensor_msgs/JointState): wheel encoder angles (rad,
    slip noise included) and speeds (rad/s), at ``~joint_states_rate``; the same at
    ``~joint_states_display_rate`` on ``joint_states_display`` (for
    robot_state_publisher, which only draws the wheels)
    ``laser/scan`` (sensor_msgs/LaserScan), frame ``laser``; no return is inf
    ``camera1/image_raw`` (sensor_msgs/Image, rgb8) and
    ``camera1/camera_info``, frame ``camera_optical``; rendered only while
    somebody subscribes, in a child process (``~camera_process``) beside the physics,
    and published at most ``~camera_latency`` s of sim time after the instant it
    shows (its stamp)
    ``ground_truth`` (nav_msgs/Odometry): the true base_link pose in frame
    ``world`` (evaluation only; twist in the child frame)
    ``collisions`` (std_msgs/UInt32, latched): contacts of the robot with a
    wall or obstacle so far
:ROS Subscribers:
    ``joint_left_controller/command``, ``joint_right_controller/command``
    (std_msgs/Float64): wheel speed targets (rad/s); ``wheel_speeds``
    (sensor_msgs/JointState, velocity = left, right rad/s): both at once, stamped with
    the odometry step they answer (the control's; a lockstep answer when listed in
    ``~sync_topics``)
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
    noise ``~wheel_slip_stddev ~wheel_slip_bias_stddev ~seed``; frames ``~world_frame
    ~map_frame ~laser_frame ~camera_frame ~base_frame``; lockstep (see
    progetto_esame.sim.lockstep and docs/interfaces.md) ``~sync_topics`` (the nodes'
    ``~lockstep`` answers the bridge waits for: each ``{topic, input: joint_states |
    scan | image | step, period, max_lag, kind}``, or a plain header-stamped topic
    held to ``~sync_max_lag`` s behind), ``~sync_timeout`` (wall s without an answer:
    the node is reported gone and not waited for; a node's first answer gets
    ``~startup_timeout`` when ``~startup_subscribers`` is set), ``~startup_timeout`` and
    ``~startup_subscribers`` ({topic: count}: at t = 0 the bridge waits, at most that
    long, for the answer publishers and for its inputs' subscribers), ``~startup_grace``
    (wall s more for the optional entries), ``~command_latency`` (s of sim time after
    its odometry stamp a stamped wheel_speeds command takes effect; 0 = next step).
    All parameters: progetto_esame.sim.params.SimBridgeParams.
"""
import math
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

from progetto_esame.common.rates import RateLimiter
from progetto_esame.common.world import WorldFileError, default_world_path, load_world
from progetto_esame.nodes.common import read_params
from progetto_esame.sim.camera_worker import CameraWorker
from progetto_esame.sim.lockstep import CommandSchedule, Lockstep, Pacer, stamp_from_raw
from progetto_esame.sim.params import SimBridgeParams
from progetto_esame.sim.simulation import Simulation, default_urdf_path
from progetto_esame.sim.static_frames import fixed_joints


def _sync_publisher(topic, msg_type):
    """A synchronous publisher (rospy's queue_size=None): publish() writes to the
    subscribers' sockets in the calling thread. rospy's queued publishers hand every
    message to one thread per subscriber and yield the GIL each time: at the bridge's
    1000 Hz that costs 3-4x the CPU. A slow subscriber then holds the simulation back
    rather than missing data, which suits a simulator."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', SyntaxWarning)   # "should be created with queue_size"
        return rospy.Publisher(topic, msg_type, queue_size=None)


class SimBridge:
    """Owns the :class:`Simulation`, publishes its sensors and applies wheel commands."""

    def __init__(self):
        prm = read_params(SimBridgeParams, 'sim_bridge')
        self.prm = prm
        world_path = prm.world or default_world_path()
        try:
            self.world = load_world(world_path)
        except WorldFileError as e:
            rospy.logfatal('sim_bridge: %s', e)
            raise SystemExit(1)
        x0, y0, yaw0 = self.world.start
        start = tuple(d if v is None else v for v, d in
                      zip((prm.x0, prm.y0, prm.yaw0), (x0, y0, yaw0)))
        if not self.world.inside(start[0], start[1]):
            rospy.logfatal('sim_bridge: start pose (%.2f, %.2f) is outside world %s',
                           start[0], start[1], world_path)
            raise SystemExit(1)
        cfg = prm.sim_config()
        self.cfg = cfg
        self.rtf_target = prm.real_time_factor
        self.max_wheel_speed = prm.max_wheel_speed
        self.gui = prm.gui
        self.sim = Simulation(self.world, prm.urdf or default_urdf_path(), cfg,
                              gui=self.gui, start_pose=start)
        # the camera renders in a child process, in parallel with the physics; a frame
        # is published ~camera_latency (sim s) after it was taken, waiting for the
        # renderer if needed: the same sim instant on any machine
        self.camera_worker = None
        self._cam_stamp = None
        self._cam_ns = 0
        self.camera_latency_ns = int(round(prm.camera_latency * 1e9))
        if prm.camera_process and not self.gui:
            try:
                self.camera_worker = CameraWorker(self.world, cfg)
            except (RuntimeError, OSError) as e:
                rospy.logwarn('sim_bridge: no camera process (%s): rendering in this one', e)
        self.sim.p.setPhysicsEngineParameter(
            numSolverIterations=prm.solver_iterations, physicsClientId=self.sim.cid)
        self.dt_ns = int(round(cfg.dt * 1e9))
        self.timers = {k: RateLimiter.from_hz(getattr(prm, k + '_rate')) for k in (
            'clock', 'joint_states', 'joint_states_display', 'laser', 'camera', 'ground_truth')}
        rospy.loginfo('sim_bridge: world %s (%s), start (%.2f, %.2f, %.2f), renderer %s, '
                      'rates %s, real_time_factor %s', self.world.name, world_path,
                      start[0], start[1], start[2], self.sim.renderer_name,
                      {k: v.rate_hz for k, v in self.timers.items()}, self.rtf_target or 'max')

        self.pub_clock = _sync_publisher('/clock', Clock)
        self.pub_js = _sync_publisher('joint_states', JointState)
        self.pub_js_display = _sync_publisher('joint_states_display', JointState)
        self._js = JointState()
        self._js.name = ['joint_left_wheel', 'joint_right_wheel']
        self.pub_scan = _sync_publisher('laser/scan', LaserScan)
        self.pub_img = _sync_publisher('camera1/image_raw', Image)
        self.pub_info = _sync_publisher('camera1/camera_info', CameraInfo)
        self.pub_gt = _sync_publisher('ground_truth', Odometry)
        self.pub_contacts = rospy.Publisher('collisions', UInt32, queue_size=1,
                                            latch=True)
        self.pub_contacts.publish(UInt32(0))
        self._reported_contacts = 0
        self._cmd_lock = threading.Lock()
        self._cmd = [0.0, 0.0]
        self._cmd_dirty = True
        # stamped wheel speeds (the control's) take effect ~command_latency after their
        # odometry step; once they come, the unstamped Float64 commands are ignored
        self._schedule = CommandSchedule(prm.command_latency)
        self._stamped = False
        rospy.Subscriber('joint_left_controller/command', Float64,
                         self._on_command, callback_args=0, queue_size=10)
        rospy.Subscriber('joint_right_controller/command', Float64,
                         self._on_command, callback_args=1, queue_size=10)
        self._static = tf2_ros.StaticTransformBroadcaster()
        static = []
        if prm.publish_world_frame:
            # the mission anchors map (and odom at start) to the world frame
            t = TransformStamped()
            t.header.frame_id, t.child_frame_id = prm.world_frame, prm.map_frame
            t.transform.rotation.w = 1.0
            static.append(t)
        # the URDF's fixed joints (laser, camera mounts) at t = 0: robot_state_publisher
        # sends them only 50 ms of sim time after it starts, and the SLAM needs the
        # laser's at the first scan (sim/static_frames.py)
        for j in fixed_joints(prm.urdf or default_urdf_path()):
            t = TransformStamped()
            t.header.frame_id, t.child_frame_id = j.parent, j.child
            (t.transform.translation.x, t.transform.translation.y,
             t.transform.translation.z) = j.xyz
            (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
             t.transform.rotation.w) = j.quaternion
            static.append(t)
        if static:
            self._static.sendTransform(static)     # one latched message: all of them
        # lockstep: do not run ahead of the nodes that close the control loop
        self._sync_subs = []
        self.lockstep = Lockstep(prm.sync, cfg.dt, prm.sync_timeout,
                                 connections=self._answer_publishers, log=rospy.logwarn,
                                 # the long first wait only where the start checked the
                                 # nodes had subscribed: else a first message they missed
                                 # would hold the start ~startup_timeout per answer
                                 first_timeout_s=(max(prm.sync_timeout, prm.startup_timeout)
                                                  if prm.startup_subscribers
                                                  else prm.sync_timeout))
        # the control's stamped wheel speeds are commands and answer in one message:
        # one subscription, so the two can never cross
        wheels = rospy.resolve_name('wheel_speeds')
        self._wheels_entry = None
        for i, spec in enumerate(prm.sync):
            if rospy.resolve_name(spec.topic) == wheels and self._wheels_entry is None:
                self._wheels_entry = i
                self._sync_subs.append(None)
            else:
                self._sync_subs.append(rospy.Subscriber(
                    spec.topic, rospy.AnyMsg, self._on_answer, callback_args=(i, spec.kind),
                    queue_size=1, tcp_nodelay=True))
        self._sub_wheels = rospy.Subscriber('wheel_speeds', JointState, self._on_wheel_speeds,
                                            queue_size=10, tcp_nodelay=True)
        if prm.sync:
            rospy.loginfo('sim_bridge: lockstep on %s', ', '.join(
                '%s (%s%s, max_lag %.3f s)' % (sp.topic, sp.input,
                                                ' every %.3f s' % sp.period if sp.period else '',
                                                sp.max_lag) for sp in prm.sync))
        self._scan_template = self._make_scan_template()
        self._info = self._make_camera_info()

    def _answer_publishers(self, index):
        """How many publishers the lockstep answer topic ``index`` has."""
        if index >= len(self._sync_subs):
            return None
        sub = self._sync_subs[index]
        return (sub or self._sub_wheels).get_num_connections()

    def _on_wheel_speeds(self, msg):
        """Both wheel commands (velocity, rad/s) stamped with the odometry step they
        answer: applied at the next physics step, then the answer is counted."""
        if len(msg.velocity) != 2:
            rospy.logwarn_throttle(1.0, 'sim_bridge: wheel_speeds with %d velocities refused '
                                   '(want left, right)', len(msg.velocity))
        else:
            if not self._stamped:
                self._stamped = True
                rospy.loginfo('sim_bridge: stamped wheel_speeds arrive: applied %.3f s after '
                              'their stamp, the Float64 commands ignored from now on',
                              self._schedule.latency_ns * 1e-9)
            self._schedule.push(msg.header.stamp.to_nsec(),
                                (float(msg.velocity[0]), float(msg.velocity[1])))
        if self._wheels_entry is not None:
            self.lockstep.answer(self._wheels_entry, msg.header.stamp.to_nsec())

    def _on_answer(self, msg, args):
        index, kind = args
        self.lockstep.answer(index, stamp_from_raw(msg._buff, kind))

    # ------------------------------------------------------------- callbacks
    def _on_command(self, msg, wheel):
        if self._stamped:
            return          # the stamped wheel_speeds carry the same command, on time
        self._set_command(msg.data, wheel)

    def _set_command(self, w, wheel):
        """One wheel's speed target (rad/s), refused with a log line when absurd."""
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
    def _make_scan_template(self):
        c = self.cfg
        m = LaserScan()
        m.header.frame_id = self.prm.laser_frame
        m.angle_min, m.angle_max = c.laser_angle_min, c.laser_angle_max
        m.angle_increment = (c.laser_angle_max - c.laser_angle_min) / (c.laser_samples - 1)
        rate = self.timers['laser'].rate_hz
        m.scan_time = 1.0 / rate if 0 < rate < float('inf') else 0.0
        m.time_increment = 0.0  # all rays of a sweep are cast at one instant
        m.range_min, m.range_max = c.laser_range_min, c.laser_range_max
        return m

    def _make_camera_info(self):
        fx, fy, cx, cy = self.sim.camera_intrinsics()
        m = CameraInfo()
        m.header.frame_id = self.prm.camera_frame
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

    def publish_camera(self, stamp, t_ns):
        """Camera tick: a frame of the current pose, rendered here or by the worker."""
        if self._cam_stamp is not None:          # the previous frame is still out
            self._collect_frame()
        if self.pub_img.get_num_connections() == 0 and not self.gui:
            return  # rendering costs ~50 ms a frame: only for somebody who listens
        if self.camera_worker is None:
            self._publish_image(self.sim.camera_image(), stamp)
            return
        self.camera_worker.request(*self.sim.camera_view())
        self._cam_stamp, self._cam_ns = stamp, t_ns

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
        if self.lockstep.entries:        # everything before the frame answered first
            self.lockstep.wait(self.sim.steps * self.dt_ns, rospy.is_shutdown)
        m = Image()
        m.header.stamp = stamp
        m.header.frame_id = self.prm.camera_frame
        m.height, m.width = img.shape[:2]
        m.encoding = 'rgb8'
        m.step = m.width * 3
        m.data = img.tobytes()
        self.pub_img.publish(m)
        self._info.header.stamp = stamp
        self.pub_info.publish(self._info)
        self.lockstep.published('image', stamp.to_nsec())

    def publish_ground_truth(self, stamp):
        if not self.pub_gt.get_num_connections():
            return
        (x, y, yaw), (vx, vy, wz) = self.sim.true_pose()
        m = Odometry()
        m.header.stamp = stamp
        m.header.frame_id = self.prm.world_frame
        m.child_frame_id = self.prm.base_frame
        m.pose.pose.position.x, m.pose.pose.position.y = x, y
        m.pose.pose.orientation.z = math.sin(yaw / 2.0)
        m.pose.pose.orientation.w = math.cos(yaw / 2.0)
        m.twist.twist.linear.x, m.twist.twist.linear.y = vx, vy
        m.twist.twist.angular.z = wz
        self.pub_gt.publish(m)

    # ------------------------------------------------------------------ loop
    def _startup(self):
        """At t = 0, before the first step: wait (at most ~startup_timeout wall s) for
        every lockstep answer topic to have its publisher and every topic of
        ~startup_subscribers its subscribers, so the nodes see the run from its start."""
        if not self.lockstep.entries and not self.prm.startup_subscribers:
            return
        pubs = {'joint_states': self.pub_js, 'scan': self.pub_scan, 'image': self.pub_img}
        want = {}
        for topic, n in self.prm.startup_subscribers.items():
            pub = pubs.get(topic)
            if pub is None:
                rospy.logwarn('sim_bridge: ~startup_subscribers: %s is not one of %s: ignored',
                              topic, ', '.join(pubs))
            else:
                want[topic] = (pub, n)

        def subscribers_there():
            return all(pub.get_num_connections() >= n for pub, n in want.values())

        t0 = time.monotonic()
        ok = self.lockstep.wait_for_publishers(self.prm.startup_timeout, rospy.is_shutdown,
                                               subscribers_there, self.prm.startup_grace)
        rospy.loginfo('sim_bridge: lockstep start %s after %.1f s wall (%s)',
                      'complete' if ok else 'INCOMPLETE', time.monotonic() - t0,
                      ', '.join('%s %d/%d' % (k, p.get_num_connections(), n)
                                for k, (p, n) in want.items()) or 'no inputs checked')

    def run(self) -> None:
        """Steps and publishes until shutdown: after each step the sensors due, then the
        lockstep wait (the nodes' answers), then the pacing to ``~real_time_factor``."""
        sim, timers, lock = self.sim, self.timers, self.lockstep
        self._startup()
        pacer = Pacer(self.rtf_target)
        log_wall, log_sim = time.monotonic(), sim.time
        cpu0 = time.process_time()
        while not rospy.is_shutdown():
            cmd = self._schedule.due(sim.steps * self.dt_ns)
            if cmd is not None:
                for wheel in (0, 1):
                    self._set_command(cmd[wheel], wheel)
            if self._cmd_dirty:
                with self._cmd_lock:
                    sim.apply_wheel_speeds(*self._cmd)
                    self._cmd_dirty = False
            sim.step()
            t_ns = sim.steps * self.dt_ns
            stamp = rospy.Time(t_ns // 1000000000, t_ns % 1000000000)
            if timers['clock'].due(t_ns):
                self.pub_clock.publish(Clock(clock=stamp))
            if timers['joint_states'].due(t_ns):
                self.publish_joint_states(stamp)
                lock.published('joint_states', t_ns)
            if timers['joint_states_display'].due(t_ns):
                self.publish_joint_states_display(stamp)
            if timers['ground_truth'].due(t_ns):
                self.publish_ground_truth(stamp)
            if timers['laser'].due(t_ns):
                # what the scan's readers need (the odometry and its tf at this stamp)
                # is answered before the scan goes out: no race between them
                if lock.entries and not lock.wait(t_ns, rospy.is_shutdown):
                    break
                self.publish_scan(stamp)
                lock.published('scan', t_ns)
            if timers['camera'].due(t_ns):
                self.publish_camera(stamp, t_ns)
            if self._cam_stamp is not None and t_ns - self._cam_ns >= self.camera_latency_ns:
                self._collect_frame()
            if sim.contact_count != self._reported_contacts:
                self._reported_contacts = sim.contact_count
                self.pub_contacts.publish(UInt32(sim.contact_count))
                rospy.logwarn('sim_bridge: contact #%d of the robot with %s at t = %.3f s',
                              sim.contact_count, sim.last_contact, t_ns * 1e-9)
            if lock.entries and not lock.wait(t_ns, rospy.is_shutdown):
                break
            now = time.monotonic()
            pause = pacer.sleep_for(t_ns * 1e-9, now)
            if pause > 0:
                time.sleep(pause)
            if now - log_wall >= 10.0:
                cpu = time.process_time()
                rospy.loginfo('sim_bridge: sim time %.1f s, real-time factor %.2f, CPU %.0f %% '
                              '%s', t_ns * 1e-9, (t_ns * 1e-9 - log_sim) / (now - log_wall),
                              100.0 * (cpu - cpu0) / (now - log_wall),
                              ('; held for ' + lock.summary()) if lock.entries else '')
                log_wall, log_sim, cpu0 = now, t_ns * 1e-9, cpu

    def close(self) -> None:
        if self.camera_worker is not None:
            self.camera_worker.close()
        self.sim.close()


def main() -> None:
    rospy.init_node('sim_bridge')
    bridge = SimBridge()
    try:
        bridge.run()
    finally:
        bridge.close()
