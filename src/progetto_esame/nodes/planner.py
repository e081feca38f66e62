"""planner: the report's Planner node: potential field, exploration, mission, map saving.

On every laser scan it runs the mission (progetto_esame.planning.mission) with the latest
odometry pose taken into the map frame (``map -> odom`` of the SLAM node's tf; the
odometry alone while there is none), feeds it every ``map``, and publishes the
potential field's force on ``cmd_planner``
as the desired acceleration (or ``theta_acc`` for the spins, ``stay_still`` to stop).
The destination is kept in the global params ``/x_f``, ``/y_f``: the node writes them
for every destination, and a user's ``rosparam set /x_f X; rosparam set /y_f Y``
while it runs is noticed within a second (polled every ``~param_poll`` s of wall
time, taken once both values stood still for ``~param_settle`` s) and becomes the
next area to explore; bad values are refused with an error, the current goal kept
and the params written back. At the end of the mission (or when the node is
stopped) the latest ``/map`` is saved in map_server's format into ``~map_folder``
(falling back to ROS_HOME, then the temp folder, if that cannot be written), the
result is published and logged, and the node exits.

``~mode goto`` only drives to ``/x_f``, ``/y_f`` (initially ``~goal``, or the params'
values) and to each new destination, with no exploration; it never exits by itself.

:ROS Publishers:
    ``cmd_planner`` (progetto_esame/planner_msg): one per laser scan
    ``~lockstep`` (std_msgs/Time): the stamp of each scan answered, after its command
    ``~path`` (nav_msgs/Path): the global path being followed (markers and path are in
    the frame of the pose in use: ``~map_frame``, or ``~odom_frame`` before the SLAM's tf)
    ``~force`` (visualization_msgs/Marker): the force as an arrow (1 m per
    ``1 / ~force_arrow_scale`` m/s^2) at the robot, frame ``~frame_id``, stamped with
    the scan it answers, one per driving command (the simulator's lockstep waits for
    it: mission.launch)
    ``~goal`` (visualization_msgs/Marker): spheres at where the field pulls now (id 0,
    green: the area, an escape goal, a 1 m step) and at the destination /x_f, /y_f
    (id 1, blue), frame ``~frame_id``, 10 Hz
    ``~status`` (std_msgs/String, latched): "phase area navigator-status" on change
    ``~result`` (std_msgs/String, latched): the mission's result as JSON: outcome
    (found / not_found / interrupted), rooms visited in order, markers found with the
    robot's position when first seen, map path, sim times; also set as param ``~result``
:ROS Subscribers:
    ``odom`` (progetto_esame/odom_msg): odom-frame pose
    ``scan`` (sensor_msgs/LaserScan)
    ``qr_data`` (std_msgs/String): decoded QR symbols
    ``map`` (nav_msgs/OccupancyGrid): planned on, and saved at the end
    tf ``~map_frame -> ~odom_frame`` (map, odom)
:ROS Parameters:
    all in :class:`progetto_esame.planning.config.PlannerNodeParams` (one dataclass,
    validated: a bad value is fatal with its name and range); the global planner's
    ``~plan_resolution``, ``~margin``, ``~unknown_cost``, ``~lookahead``, ``~eta_min``,
    ``~max_replans``, the frontiers' ``~frontier_*``, and
    ``~world`` (world yaml, default the package's config/world.yaml: its rooms, bounds
    and start), or ``~mission_file`` (planning/mission_file.py: rooms, bounds, start,
    room order, wanted marker; no world file read, its order and wanted marker replace
    ``~rooms`` and ``~wanted_marker``), ``~urdf``
    (laser mount), ``~mode`` (mission | goto), ``~goal`` ([x, y], goto mode), ``~seed``;
    field: ``~k_a`` (20), ``~attractive_switch`` (1 m), ``~k_r`` (4), ``~eta_0`` (1.2 m),
    ``~gamma`` (2), ``~max_run`` (20 rays), ``~corner_prominence`` (0.05 m);
    navigation: ``~goal_tolerance``, ``~near_goal_radius``, ``~near_goal_window``,
    ``~stuck_window``, ``~stuck_progress``, ``~escape_time`` (60 s), ``~escape_goals``,
    ``~escape_min_clearance``, ``~escape_min_distance``, ``~escape_max_distance``,
    ``~escape_margin``, ``~escape_far_fraction``, ``~escape_tolerance``, ``~escape_stuck_window``,
    ``~max_escapes``, ``~corridor_half_width``, ``~align_angle``, ``~align_done``,
    ``~spin_acc``; exploration: ``~step`` (1 m), ``~obstacle_distance`` (2.2 m),
    ``~spin_timeout``, ``~turn_tolerance``, ``~step_timeout``, ``~max_cycles``,
    ``~max_turns``, ``~time_budget``, ``~room_margin``; mission: ``~rooms``
    ([room3, room2, room1]), ``~wanted_marker`` (id1), ``~goal_clearance``,
    ``~home_attempts``, ``~map_folder`` (the package's maps/), ``~map_name`` (map);
    node: ``~frame_id`` (odom), ``~odom_timeout`` (1 s), ``~param_poll`` (0.1 s),
    ``~param_settle`` (0.7 s), ``~force_arrow_scale`` (0.05), ``~exit_when_done`` (true).
"""
import json
import math
import os
import tempfile
import threading
import time
import traceback

import numpy as np
import rospy
import tf2_ros
from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import OccupancyGrid, Path
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String
from visualization_msgs.msg import Marker

from progetto_esame.common.geometry import compose, yaw_from_quaternion
from progetto_esame.common.map_io import MapData, save_map_with_fallback
from progetto_esame.common.paths import package_path
from progetto_esame.common.robot_model import load_robot_model
from progetto_esame.msg import odom_msg, planner_msg, planner_stamped, qr_verdict, slam_scan
from progetto_esame.nodes.common import LockstepAnswer, read_params, world_from_param
from progetto_esame.planning.config import PlannerNodeParams
from progetto_esame.planning.goal_input import GoalInput
from progetto_esame.planning.mission import GotoMission, Mission
from progetto_esame.planning.mission_file import MissionFileError, load_mission
from progetto_esame.planning.potential_field import Scan
from progetto_esame.planning.slam_input import PoseHistory
from progetto_esame.sim.stamped import StampedStream


def package_maps_folder():
    """The package's maps/ folder (where the report saves the map)."""
    try:
        import rospkg
        return os.path.join(rospkg.RosPack().get_path('progetto_esame'), 'maps')
    except Exception:                                   # not in a ROS package path
        return package_path('maps')


def ros_home():
    """ROS_HOME, or ~/.ros as ROS uses by default."""
    return os.environ.get('ROS_HOME') or os.path.join(os.path.expanduser('~'), '.ros')



class PlannerNode:
    """Holds the mission, feeds it with the topics, publishes its commands."""

    def __init__(self):
        gp = rospy.get_param
        mission_file = gp('~mission_file', '')
        if mission_file:
            try:
                mf = load_mission(mission_file)
            except MissionFileError as e:
                rospy.logfatal('planner: %s', e)
                raise SystemExit(1)
            self.world, world_path = mf.world, mission_file
        else:
            mf = None
            self.world, world_path = world_from_param('planner')
        try:
            model = load_robot_model(gp('~urdf', None))
            self.laser_xy = model.mount('laser')[:2]
            radius = model.base_radius
        except Exception as e:                          # noqa: BLE001 (any URDF problem)
            rospy.logfatal('planner: robot model not read from the URDF: %s', e)
            raise SystemExit(1)
        p = read_params(PlannerNodeParams, 'planner')
        p.robot_radius = float(radius)                  # the URDF's, never a copied constant
        self.p = p
        nav, explore, mp = p.parts()
        if mf is not None:                              # the mission file's order and marker
            mp.rooms, mp.wanted_marker = list(mf.order), mf.wanted_marker
        self.rng = np.random.default_rng(p.seed)
        self.mode = p.mode
        self.frame_id = p.odom_frame    # the frame of the pose in use (map once tf has it)
        self.map_folder = p.map_folder or package_maps_folder()
        if self.mode == 'goto':
            goal = gp('~goal', None)
            if goal is not None:
                ok = isinstance(goal, (list, tuple)) and len(goal) == 2
                if not ok:
                    rospy.logerr('planner: ~goal = %r is not [x, y]: ignored', goal)
                    goal = None
            self.mission = GotoMission(self.world, None, nav, self.rng)
            if goal is not None:
                ok, why = self.mission.request_area(0.0, goal[0], goal[1])
                if not ok:
                    rospy.logerr('planner: ~goal refused: %s', why)
            desc = 'goto mode'
        else:
            self.mission = Mission(self.world, mp, nav, explore, self.rng)
            desc = 'rooms %s, wanted marker %r' % (mp.rooms, mp.wanted_marker)
        rospy.loginfo('planner: world %s (%s), %s, k_a %g, k_r %g, eta_0 %g, gamma %g, '
                      'split > %d rays, robot radius %.3f m + margin %.3f m, seed %d, map '
                      'folder %s', self.world.name, world_path, desc, p.k_a, p.k_r, p.eta_0,
                      p.gamma, p.max_run, p.robot_radius, p.margin, p.seed, self.map_folder)

        self.lock = threading.RLock()
        self.pose = None                # odometry pose (odom frame)
        self.t_pose = None
        # by stamp: a scan is planned with the pose at its stamp (2.5 s kept: a QR verdict
        # is placed at its frame's, ~qr_latency back)
        self.poses = PoseHistory(keep=256)
        self.pose_cond = threading.Condition()
        self.grid = None
        # the stamped inputs used by stamp (~slam_latency, ~qr_latency > 0)
        self.slam_states = StampedStream()    # (map -> odom, /map stamp ns) per SLAM scan
        self.maps = StampedStream(keep=4)     # MapData by its stamp
        self.verdicts = StampedStream()       # [symbols] per camera frame
        self._map_ns = None                   # stamp of the /map in use
        self._warned = set()
        self.done = False               # result given (mission over or interrupted)
        self.goal_input = GoalInput(p.param_settle)
        self._written = None            # (x_f, y_f) this node wrote last
        self._status = None
        self._t_goals = None
        self._t_path = None
        self.tf_buffer = tf2_ros.Buffer(cache_time=rospy.Duration(10.0))
        self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)
        self.lockstep = LockstepAnswer()
        self.pub_cmd = rospy.Publisher('cmd_planner', planner_msg, queue_size=5)
        # the same command stamped with the scan it answers (planner_msg, the report's,
        # has no header): the control applies it by stamp under the lockstep
        self.pub_cmd_stamped = rospy.Publisher('~cmd_stamped', planner_stamped, queue_size=100)
        self._scan_stamp = None
        self._scan_time = 0.0
        self._scan_gaps = []            # ns between the last scans: the period promised
        self.pub_force = rospy.Publisher('~force', Marker, queue_size=5)
        self.pub_goal = rospy.Publisher('~goal', Marker, queue_size=5)
        self.pub_path = rospy.Publisher('~path', Path, queue_size=2)
        self.pub_status = rospy.Publisher('~status', String, queue_size=5, latch=True)
        self.pub_result = rospy.Publisher('~result', String, queue_size=1, latch=True)
        rospy.Subscriber('odom', odom_msg, self._on_odom, queue_size=5, tcp_nodelay=True)
        rospy.Subscriber('scan', LaserScan, self._on_scan, queue_size=3)
        self.sub_verdict = self.sub_state = None
        if p.qr_latency > 0:
            self.sub_verdict = rospy.Subscriber('qr_verdict', qr_verdict, self._on_verdict,
                                                queue_size=100, tcp_nodelay=True)
        else:
            rospy.Subscriber('qr_data', String, self._on_qr, queue_size=50)
        if p.slam_latency > 0:
            self.sub_state = rospy.Subscriber('slam_state', slam_scan, self._on_slam_state,
                                              queue_size=100, tcp_nodelay=True)
        self.sub_map = rospy.Subscriber('map', OccupancyGrid, self._on_map,
                                        queue_size=4 if p.slam_latency > 0 else 1,
                                        buff_size=1 << 24)
        rospy.on_shutdown(self._on_shutdown)
        self._poller = threading.Thread(target=self._poll_params, daemon=True)
        self._poller.start()

    def map_pose(self, pose, t_scan: float):
        """The odometry pose in the map frame: composed with the SLAM node's map -> odom
        at ``t_scan - ~slam_latency`` (the newest with ~slam_latency 0, or when there is
        none that old yet); the odometry alone while there is none (no map yet)."""
        tf_errors = (tf2_ros.LookupException, tf2_ros.ConnectivityException,
                     tf2_ros.ExtrapolationException)
        tr = None
        if self.p.slam_latency > 0 and t_scan > self.p.slam_latency:
            try:
                tr = self.tf_buffer.lookup_transform(self.p.map_frame, self.p.odom_frame,
                                                     rospy.Time.from_sec(t_scan - self.p.slam_latency))
            except tf_errors:
                tr = None
        if tr is None:
            try:
                tr = self.tf_buffer.lookup_transform(self.p.map_frame, self.p.odom_frame,
                                                     rospy.Time(0))
            except tf_errors:
                self.frame_id = self.p.odom_frame
                return pose
        q = tr.transform.rotation
        m_o = (tr.transform.translation.x, tr.transform.translation.y, yaw_from_quaternion(q))
        self.frame_id = self.p.map_frame
        return tuple(compose(m_o, pose))

    # ------------------------------------------------------------- callbacks
    def _on_odom(self, msg):
        pose = (msg.position.x, msg.position.y, msg.yaw)
        if not all(math.isfinite(v) for v in pose):
            rospy.logwarn_throttle(2.0, 'planner: odometry ignored, not finite: %r', pose)
            return
        with self.lock:
            self.pose = pose
            self.t_pose = msg.header.stamp.to_sec()
        with self.pose_cond:
            self.poses.add(self.t_pose, pose)
            self.pose_cond.notify_all()

    def _on_map(self, msg):
        info = msg.info
        if info.width * info.height != len(msg.data) or info.width == 0:
            rospy.logwarn_throttle(10.0, 'planner: /map ignored: %d x %d cells but %d values',
                                   info.width, info.height, len(msg.data))
            return
        grid = MapData(np.asarray(msg.data, dtype=np.int8).reshape(info.height, info.width),
                       float(info.resolution),
                       (info.origin.position.x, info.origin.position.y,
                        yaw_from_quaternion(info.origin.orientation)))
        if abs(grid.origin[2]) > 1e-6:
            rospy.logwarn_throttle(10.0, 'planner: /map origin yaw %.3f rad != 0: not planned on',
                                   grid.origin[2])
            with self.lock:
                self.grid = grid
            return
        if self.p.slam_latency > 0:                   # applied by the scan it is due at
            self.maps.add(msg.header.stamp.to_nsec(), grid)
            return
        with self.lock:
            self._set_map(grid, msg.header.stamp.to_sec())

    def _set_map(self, grid, stamp: float) -> None:
        """The map the mission plans on from now (the lock held)."""
        self.grid = grid
        if not self.done:
            self.mission.set_map(grid.data, grid.resolution, grid.origin[:2], stamp)

    def _on_slam_state(self, msg):
        self.slam_states.add(msg.header.stamp.to_nsec(),
                             ((msg.x, msg.y, msg.yaw), msg.map_stamp.to_nsec()))

    def _on_verdict(self, msg):
        self.verdicts.add(msg.header.stamp.to_nsec(), list(msg.symbols))

    def _wait_stream(self, stream, target_ns: int, sub, what: str, use_period: bool = True) -> None:
        """Waits until ``stream`` is complete at ``target_ns`` (its producer connected, or
        nothing from it yet); a timeout is a warning, once until it comes back."""
        if target_ns < 0:
            return
        if sub.get_num_connections() == 0 and stream.received > 0:
            return                                      # the producer is gone
        was_gone = stream.gone
        ok = stream.wait_complete(target_ns, self.p.input_wait, rospy.is_shutdown, use_period)
        if not ok and not was_gone and not rospy.is_shutdown():
            rospy.logwarn('planner: no %s up to %.3f s within %.1f s wall (~input_wait): '
                          'not waited for until it comes', what, target_ns * 1e-9,
                          self.p.input_wait)

    def _slam_at(self, t_ns: int):
        """With ~slam_latency: (map -> odom, MapData or None) as the SLAM had them after
        its newest scan at or before t - ~slam_latency, waited for until in; (None,
        None) before its first scan."""
        target = t_ns - int(round(self.p.slam_latency * 1e9))
        self._wait_stream(self.slam_states, target, self.sub_state, 'slam_gmapping scan state')
        st = self.slam_states.at(target)
        if st is None:
            return None, None
        m_o, map_ns = st[1]
        grid = None
        if map_ns > 0 and map_ns != self._map_ns:
            self._wait_stream(self.maps, map_ns, self.sub_map, '/map', use_period=False)
            got = self.maps.at(map_ns)
            if got is not None and got[0] != self._map_ns:
                self._map_ns = got[0]
                grid = got[1]
        return m_o, grid

    def _verdicts_due(self, t_ns: int):
        """With ~qr_latency: every QR verdict of a frame stamped at or before t -
        ~qr_latency not acted on yet, oldest first, waited for until in."""
        target = t_ns - int(round(self.p.qr_latency * 1e9))
        self._wait_stream(self.verdicts, target, self.sub_verdict, 'QR verdict')
        return self.verdicts.take_until(target) if target >= 0 else []

    def _on_qr(self, msg):
        with self.lock:
            if self.done:
                return
            self.mission.on_marker(rospy.get_time(), msg.data, self.pose)
            self._log_events()

    def _on_scan(self, msg):
        if self._scan_stamp is not None and msg.header.stamp > self._scan_stamp:
            self._scan_gaps = (self._scan_gaps + [(msg.header.stamp - self._scan_stamp).to_nsec()])[-8:]
        self._scan_stamp = msg.header.stamp
        self._scan_time = msg.scan_time
        try:
            self._answer_scan(msg)
        finally:
            self.lockstep.answer(msg.header.stamp)      # after the command for this scan

    def _answer_scan(self, msg):
        t = msg.header.stamp.to_sec()
        n = len(msg.ranges)
        if n < 3 or not (math.isfinite(msg.angle_increment) and msg.angle_increment != 0.0
                         and math.isfinite(msg.angle_min)):
            rospy.logwarn_throttle(5.0, 'planner: scan ignored: %d ranges, angle_min %r, '
                                   'increment %r', n, msg.angle_min, msg.angle_increment)
            self._publish(planner_msg(stay_still=True))
            return
        # the odometry at the scan's stamp is published before the scan (the bridge's
        # lockstep) but on another connection: wait for it a little (wall s)
        with self.pose_cond:
            self.pose_cond.wait_for(lambda: self.poses.complete_at(t) or rospy.is_shutdown(),
                                    timeout=self.p.odom_wait)
            at = self.poses.at(t)
        # the SLAM's state and the QR verdicts by their stamps, waited for (no lock held:
        # their callbacks only fill their streams)
        t_ns = msg.header.stamp.to_nsec()
        m_o, grid = self._slam_at(t_ns) if self.p.slam_latency > 0 else (None, None)
        verdicts = self._verdicts_due(t_ns) if self.p.qr_latency > 0 else []
        with self.lock:
            if at is not None:
                self.t_pose, self.pose = at
            if self.pose is None:
                rospy.loginfo_throttle(10.0, 'planner: waiting for odom')
                self._publish(planner_msg(stay_still=True))
                return
            if abs(t - self.t_pose) > self.p.odom_timeout:
                rospy.logwarn_throttle(2.0, 'planner: odometry is %.2f s old at the scan: '
                                       'stopping', t - self.t_pose)
                self._publish(planner_msg(stay_still=True))
                return
            scan = Scan(np.asarray(msg.ranges, dtype=float), msg.angle_min, msg.angle_increment,
                        msg.range_max, self.laser_xy[0], self.laser_xy[1])
            if self.p.slam_latency > 0:
                if grid is not None:
                    self._set_map(grid, self._map_ns * 1e-9)
                if m_o is None:
                    self.frame_id = self.p.odom_frame
                    pose = self.pose
                else:
                    self.frame_id = self.p.map_frame
                    pose = tuple(compose(m_o, self.pose))
            else:
                pose = self.map_pose(self.pose, t)
            if not self.done:
                for stamp_ns, symbols in verdicts:
                    seen = self.poses.at(stamp_ns * 1e-9)
                    for text in symbols:
                        self.mission.on_marker(stamp_ns * 1e-9, text,
                                               seen[1] if seen is not None else self.pose)
                self._log_events()
            if self.done:
                self._publish(planner_msg(stay_still=True))
                return
            try:
                cmd = self.mission.step(t, pose, scan)
            except Exception:                           # noqa: BLE001 (never die on one scan)
                rospy.logerr_throttle(5.0, 'planner: mission step failed, stopping the robot: %s',
                                      traceback.format_exc())
                self._publish(planner_msg(stay_still=True))
                return
            self._log_events()
            self._publish(planner_msg(acc_x=cmd.acc_x, acc_y=cmd.acc_y,
                                      theta_acc=cmd.theta_acc, stay_still=cmd.stay_still))
            self._publish_force(msg.header.stamp, pose)
            if self._t_goals is None or t - self._t_goals >= self.p.goal_period or t < self._t_goals:
                self._t_goals = t
                self._publish_goals(msg.header.stamp)
                self._publish_path(msg.header.stamp)
            self._write_destination()
            self._publish_status()
            finished = self.mission.finished and not self.done
        if finished:
            threading.Thread(target=self._finish, daemon=True).start()

    # ------------------------------------------------------------- outputs
    def _publish(self, m):
        try:
            self.pub_cmd.publish(m)
            js = planner_stamped(acc_x=m.acc_x, acc_y=m.acc_y, theta_acc=m.theta_acc,
                                 stay_still=m.stay_still)
            js.header.stamp = self._scan_stamp if self._scan_stamp is not None else rospy.Time.now()
            # the next command comes a scan period later: the scans' shortest gap, else
            # the laser's scan_time (the first scan); promised 10 % short, as the
            # simulator's first scan comes one physics step into its period
            gap = min(self._scan_gaps) * 1e-9 if self._scan_gaps else self._scan_time
            if math.isfinite(gap) and gap > 0:
                js.period = rospy.Duration.from_sec(0.9 * gap)
            self.pub_cmd_stamped.publish(js)
        except rospy.ROSException:
            pass                                        # shutting down

    def _log_events(self):
        for e in self.mission.events:
            rospy.loginfo('planner: %s', e)
        self.mission.events = []

    def _publish_force(self, stamp, pose):
        f = self.mission.nav.force
        m = Marker()
        m.header.stamp, m.header.frame_id = stamp, self.frame_id
        m.ns, m.id, m.type, m.action = 'planner_force', 0, Marker.ARROW, Marker.ADD
        k = self.p.force_arrow_scale
        m.points = [Point(pose[0], pose[1], 0.2),
                    Point(pose[0] + k * f[0], pose[1] + k * f[1], 0.2)]
        m.scale.x, m.scale.y, m.scale.z = 0.03, 0.06, 0.08
        m.color.r, m.color.g, m.color.b, m.color.a = 1.0, 0.3, 0.0, 1.0
        m.pose.orientation.w = 1.0
        self.pub_force.publish(m)

    def _publish_path(self, stamp):
        path = self.mission.nav.path
        m = Path()
        m.header.stamp, m.header.frame_id = stamp, self.frame_id
        if path is not None:
            for x, y in path:
                ps = PoseStamped()
                ps.header = m.header
                ps.pose.position.x, ps.pose.position.y = float(x), float(y)
                ps.pose.orientation.w = 1.0
                m.poses.append(ps)
        self.pub_path.publish(m)

    def _publish_goals(self, stamp):
        for i, (g, rgb) in enumerate(((self.mission.goal, (0.1, 0.9, 0.2)),
                                      (self.mission.destination, (0.2, 0.4, 1.0)))):
            s = Marker()
            s.header.stamp, s.header.frame_id = stamp, self.frame_id
            s.ns, s.id, s.type = 'planner_goal', i, Marker.SPHERE
            if g is None:
                s.action = Marker.DELETE
            else:
                s.action = Marker.ADD
                s.pose.position.x, s.pose.position.y, s.pose.position.z = g[0], g[1], 0.1
                s.pose.orientation.w = 1.0
                s.scale.x = s.scale.y = s.scale.z = 0.2 if i == 0 else 0.3
                s.color.r, s.color.g, s.color.b = rgb
                s.color.a = 0.8
            self.pub_goal.publish(s)

    def _publish_status(self):
        area = getattr(self.mission.area, 'name', '') if self.mission.area is not None else ''
        s = '%s %s %s' % (self.mission.phase, area or '-', self.mission.nav.status)
        if s != self._status:
            self._status = s
            self.pub_status.publish(String(s))

    def _write_destination(self):
        d = self.mission.destination
        if d is None or d == self._written:
            return
        self._written = (float(d[0]), float(d[1]))
        rospy.set_param('/x_f', self._written[0])
        rospy.set_param('/y_f', self._written[1])
        self.goal_input.wrote(self._written)

    # ------------------------------------------------------------- /x_f, /y_f
    def _poll_params(self):
        """Wall-clock loop: a user's new /x_f, /y_f becomes the next area (GoalInput decides when)."""
        while not rospy.is_shutdown() and not self.done:
            time.sleep(self.p.param_poll)               # wall-clock polling, not a synchronisation
            try:
                # cached: the master pushes changes, so polling costs it nothing
                now = self.goal_input.update(rospy.get_param_cached('/x_f', None),
                                             rospy.get_param_cached('/y_f', None))
            except Exception:                           # noqa: BLE001 (master gone)
                continue
            if now is None:
                continue
            with self.lock:
                if self.done:
                    break
                ok, why = self.mission.request_area(rospy.get_time(), now[0], now[1])
                self._log_events()
                if ok:
                    rospy.loginfo('planner: new destination from /x_f, /y_f: (%s, %s)', *now)
                    self._write_destination()
                    self.goal_input.wrote((float(now[0]), float(now[1])))
                    self._written = (float(now[0]), float(now[1]))
                else:
                    d = self.mission.destination
                    rospy.logerr('planner: refused /x_f = %r, /y_f = %r: %s; keeping the '
                                 'current goal %s', now[0], now[1], why,
                                 '(%.2f, %.2f)' % d if d else 'none')
                    if d is not None:
                        self._written = None
                        self._write_destination()

    # ------------------------------------------------------------- the end
    def save_map(self):
        """Saves the latest /map; returns the yaml path or '' (and says why)."""
        with self.lock:
            grid = self.grid
        if grid is None:
            rospy.logerr('planner: no /map received: no map to save')
            return ''
        folder = self.map_folder
        try:                                            # a user may have changed it meanwhile
            folder = str(rospy.get_param('~map_folder', '') or folder)
        except Exception:                               # noqa: BLE001 (master already gone)
            pass
        path, errors = save_map_with_fallback(
            [folder, ros_home(), tempfile.gettempdir()], self.p.map_name, grid)
        for e in errors:
            rospy.logerr('planner: %s', e)
        if path is None:
            rospy.logerr('planner: the map could not be saved anywhere')
            return ''
        if errors:
            rospy.logwarn('planner: map saved in the fallback folder instead: %s', path)
        rospy.loginfo('planner: map saved: %s (+ .pgm), %d x %d cells at %.3f m', path,
                      grid.width, grid.height, grid.resolution)
        return path

    def _give_result(self, outcome=None):
        with self.lock:
            if self.done:
                return None
            self.done = True
            result = self.mission.result(outcome)
        result['map_path'] = self.save_map()
        result['sim_time'] = rospy.get_time()
        text = json.dumps(result)
        try:
            self.pub_result.publish(String(text))
            rospy.set_param('~result', text)
        except Exception:                               # noqa: BLE001 (shutting down)
            pass
        rospy.loginfo('planner: mission result: %s', text)
        return result

    def _finish(self):
        r = self._give_result()
        if r is None:
            return
        rospy.loginfo('planner: outcome %s; rooms %s; markers %s', r['outcome'],
                      [v['name'] for v in r.get('rooms_visited', [])],
                      [m['id'] for m in r.get('markers', [])])
        if self.p.exit_when_done:
            # the result is latched and in the ~result param: wait until every subscriber
            # connected to ~result has been sent it (at most 5 s wall), then exit
            deadline = time.monotonic() + 5.0
            while not self._result_delivered() and time.monotonic() < deadline:
                time.sleep(0.05)                        # polling a condition, not a fixed wait
            rospy.signal_shutdown('mission finished')

    def _result_delivered(self) -> bool:
        """True when every live connection of ~result has been sent a message."""
        try:
            conns = self.pub_result.impl.get_stats()[2]
        except Exception:                               # noqa: BLE001 (rospy internals moved)
            return True
        return all(n >= 1 for _, _, n, alive in conns if alive)

    def _on_shutdown(self):
        if not self.done:
            rospy.loginfo('planner: stopped before the end of the mission: saving what was mapped')
            self._give_result('interrupted' if self.mode == 'mission' else None)


def main() -> None:
    rospy.init_node('planner')
    try:
        PlannerNode()
    except SystemExit:
        raise
    rospy.spin()
