"""slam_gmapping: laser SLAM with a Rao-Blackwellized particle filter, a drop-in for ROS's.

The filter is :mod:`progetto_esame.slam` (numpy); this node feeds it each laser
scan with the odometry pose of the robot at the scan's stamp, read from tf
(``odom_frame -> base_frame``), and the laser's mounting (``base_frame -> laser``,
from robot_state_publisher's /tf_static), as slam_gmapping does. The particles
start at the first odometry pose, so the map frame is the odometry frame at start
(in this project odom starts at the world's start pose: map = world).

With ``~clear_no_return true`` (config/gmapping.yaml; off by default, as ROS's node
drops them) beams reported as +inf clear free space up to min(range_max, maxUrange).
Scans whose beam count or angle range
differ from the first one's are refused with a warning. Works the same on a bag
(``rosbag play --clock``); when the clock jumps back (a bag restarts) the map is
started over.

:ROS Publishers:
    ``map`` (nav_msgs/OccupancyGrid, latched): the best particle's map, at most
    every ``~map_update_interval`` s (scan time), after an integrated scan;
    -1 unknown, 0 free, 100 occupied (hits / visits > ``~occ_thresh``)
    ``map_metadata`` (nav_msgs/MapMetaData, latched)
    ``~entropy`` (std_msgs/Float64): entropy of the particle weights, per integrated scan
    tf ``~map_frame -> ~odom_frame`` every ``~transform_publish_period`` s, stamped
    ``~tf_delay`` s ahead so lookups at scan time succeed; with ``~tf_per_scan``
    (the mission's lockstep) once per scan instead, stamped with the scan's stamp
    ``~scan_state`` (progetto_esame/slam_scan): one per answered scan, before its
    ``~lockstep`` answer: map -> odom after it, the current /map's stamp
:ROS Subscribers:
    ``scan`` (sensor_msgs/LaserScan; remap it), ``/tf``, ``/tf_static``
:ROS Parameters:
    one dataclass, :class:`progetto_esame.slam.node_params.SlamNodeParams`:
    slam_gmapping's names and defaults (``~particles`` 30, ``~srr`` 0.1, ``~srt`` 0.2,
    ``~str`` 0.1, ``~stt`` 0.2 as C++ gmapping's motion model uses them, ...), the
    frames (``~base_frame`` base_link, ``~odom_frame`` odom, ``~map_frame`` map; a
    leading slash is stripped), ``~map_update_interval`` 5 s, ``~transform_publish_period``
    0.05 s, ``~tf_delay``, ``~tf_timeout`` 5 s (scan time a scan waits for its odometry
    tf), ``~scan_queue`` 100 (scans waiting; beyond, the oldest are dropped with a
    throttled warning giving the counts), ``~throttle_scans`` 1, ``~seed`` -1; the
    extensions ``~clear_no_return``, ``~icp_iterations``, ``~odom_prior_xy``,
    ``~odom_prior_theta``, ``~free_cell_test``, ``~particle_free_space``, ``~exact_score``
    default off
    (then the particles' maps hold end points only and /map is ray-cast from the best
    trajectory, as C++ slam_gmapping's). Accepted and unused: ``~llsamplerange
    ~llsamplestep ~lasamplerange ~lasamplestep`` (off in gmapping's code too).

Scans go through a tf message filter: the subscriber's callback only queues them
(bounded, ``~scan_queue``), a worker thread takes them in order, waits for the
odometry transform at each one's stamp (up to ``~tf_timeout`` of scan time) and
feeds the filter, so no scan is dropped at rates the filter sustains and no
callback blocks. Each scan, integrated or skipped, is answered on ``~lockstep``
after its outputs. A ``map -> odom`` on /tf from another node (a bag's recorded
run) is warned about. Frame ids with tf1's leading slash are accepted.
"""
import math
import threading
import traceback
from typing import Optional

import numpy as np
import rospy
import tf2_ros
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import MapMetaData, OccupancyGrid
from rospy.numpy_msg import numpy_msg
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Float64
from tf2_msgs.msg import TFMessage

from progetto_esame.common.geometry import yaw_from_quaternion
from progetto_esame.msg import slam_scan
from progetto_esame.nodes.common import LockstepAnswer, read_params
from progetto_esame.slam import GridSlamProcessor, LaserGeometry
from progetto_esame.slam.node_params import SlamNodeParams, strip_slash
from progetto_esame.slam.scan_queue import ScanQueue

_UNUSED = ('llsamplerange', 'llsamplestep', 'lasamplerange', 'lasamplestep')
_WAIT = 0.1          # s (wall) a waiting worker re-checks shutdown and the clock


def rotation_matrix(q) -> np.ndarray:
    """3 x 3 rotation matrix of a geometry_msgs quaternion."""
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


class SlamGMapping:
    """Holds the filter, the tf buffer, the scan queue and its worker, the publishers."""

    def __init__(self) -> None:
        self.params = p = read_params(SlamNodeParams, 'slam_gmapping')
        for name in _UNUSED:
            if rospy.has_param('~' + name):
                rospy.loginfo('slam_gmapping: ~%s is accepted but unused (as in gmapping)', name)
        self.base_frame, self.odom_frame, self.map_frame = p.base_frame, p.odom_frame, p.map_frame
        self.tf_delay = p.tf_delay if p.tf_delay >= 0 else p.transform_publish_period
        self.slam = GridSlamProcessor(p, seed=None if p.seed < 0 else p.seed)

        # our own tf listener (/tf, /tf_static): frame ids stripped of tf1's slash, and
        # map -> odom left out (we never look it up; a bag's recorded one, stamped
        # ahead, would make tf2 call each of ours old)
        self.tf_buffer = tf2_ros.Buffer(rospy.Duration(30.0), debug=False)
        self.tf_broadcaster = tf2_ros.TransformBroadcaster()
        # numpy_msg: the int8 cells are serialised straight from the array
        self.pub_map = rospy.Publisher('map', numpy_msg(OccupancyGrid), queue_size=1, latch=True)
        self.pub_meta = rospy.Publisher('map_metadata', MapMetaData, queue_size=1, latch=True)
        self.pub_entropy = rospy.Publisher('~entropy', Float64, queue_size=10)
        self.lockstep = LockstepAnswer()
        # one per answered scan, before its ~lockstep answer: map -> odom after it and
        # which /map is current (the planner reads them by the scan's stamp)
        self.pub_scan_state = rospy.Publisher('~scan_state', slam_scan, queue_size=100)
        self._integrated = False

        self._lock = threading.Lock()
        self.map_to_odom = np.zeros(3)
        self._last_tf_stamp = None
        self.laser = None                # (frame, n, angle_min, angle_max) of the first scan
        self.scans = 0                   # scans received
        self.skipped_tf = 0              # scans given up waiting for their transform
        self.foreign_map_odom = 0        # map -> odom transforms from other nodes
        self.last_stamp = None
        self.last_map_stamp = None
        rospy.loginfo('slam_gmapping: %d particles, srr %g srt %g str %g stt %g, update every '
                      '%g m / %g rad, minimumScore %g, maxUrange %s maxRange %s, map x [%g, %g] '
                      'y [%g, %g] at %g m, frames %s -> %s -> %s; extensions: clear_no_return '
                      '%s, icp_iterations %d, odom_prior %g m %g rad, free_cell_test %s, '
                      'particle_free_space %s, exact_score %s', p.particles, p.srr, p.srt,
                      p.str, p.stt, p.linearUpdate, p.angularUpdate, p.minimumScore,
                      p.maxUrange, p.maxRange, p.xmin, p.xmax, p.ymin, p.ymax, p.delta,
                      self.map_frame, self.odom_frame, self.base_frame, p.clear_no_return,
                      p.icp_iterations, p.odom_prior_xy, p.odom_prior_theta, p.free_cell_test,
                      p.particle_free_space, p.exact_score)
        self.queue = ScanQueue(p.scan_queue)
        self.worker = threading.Thread(target=self._work, name='slam_gmapping_worker',
                                       daemon=True)
        self.worker.start()
        rospy.on_shutdown(self.stop)
        self.sub_tf = rospy.Subscriber('/tf', TFMessage, self.on_tf, queue_size=100)
        self.sub_tf_static = rospy.Subscriber('/tf_static', TFMessage, self.on_tf_static,
                                              queue_size=100)
        self.sub = rospy.Subscriber('scan', LaserScan, self.on_scan, queue_size=p.scan_queue,
                                    buff_size=1 << 22)
        if p.transform_publish_period > 0 and not p.tf_per_scan:
            self.timer = rospy.Timer(rospy.Duration(p.transform_publish_period),
                                     self.publish_transform)

    def stop(self) -> None:
        """Ends the worker (shutdown: the end of a bag leaves no wait behind)."""
        self.queue.close()

    # ------------------------------------------------------------------ tf
    def on_tf_static(self, msg: TFMessage) -> None:
        """Static transforms into the buffer (slashes stripped)."""
        caller = msg._connection_header.get('callerid', '?')
        for t in msg.transforms:
            t.header.frame_id = strip_slash(t.header.frame_id)
            t.child_frame_id = strip_slash(t.child_frame_id)
            self.tf_buffer.set_transform_static(t, caller)
        self.queue.notify()

    def on_tf(self, msg: TFMessage) -> None:
        """Transforms into the buffer (slashes stripped), waking a worker waiting for one;
        a map -> odom from another node is left out and warned about."""
        caller = msg._connection_header.get('callerid', '?')
        ours = caller == rospy.get_name()
        for t in msg.transforms:
            t.header.frame_id = strip_slash(t.header.frame_id)
            t.child_frame_id = strip_slash(t.child_frame_id)
            if t.header.frame_id == self.map_frame and t.child_frame_id == self.odom_frame:
                if not ours:
                    self._foreign(caller)
                continue
            self.tf_buffer.set_transform(t, caller)
        self.queue.notify()

    def _foreign(self, caller: str) -> None:
        self.foreign_map_odom += 1
        if self.foreign_map_odom == 1:
            rospy.logwarn('slam_gmapping: %s also publishes %s -> %s on /tf (a bag\'s recorded '
                          'SLAM run?); tf users will see two authorities. Filter it out of the '
                          'bag (rosbag filter) or remap its /tf', caller, self.map_frame,
                          self.odom_frame)
        else:
            rospy.logwarn_throttle(30.0, 'slam_gmapping: %d transforms %s -> %s from %s so far',
                                   self.foreign_map_odom, self.map_frame, self.odom_frame, caller)

    def publish_transform(self, _event=None, stamp: Optional[rospy.Time] = None) -> None:
        """Broadcasts map -> odom: stamped ``stamp`` (a scan's, ~tf_per_scan), else the
        clock future-dated by tf_delay like gmapping's."""
        with self._lock:
            x, y, th = self.map_to_odom
        t = TransformStamped()
        try:
            t.header.stamp = stamp if stamp is not None else \
                rospy.Time.now() + rospy.Duration(self.tf_delay)
        except rospy.ROSInterruptException:
            return
        with self._lock:                 # tf2 warns about a repeated stamp: skip it
            if self._last_tf_stamp is not None and t.header.stamp <= self._last_tf_stamp:
                return
            self._last_tf_stamp = t.header.stamp
        t.header.frame_id = self.map_frame
        t.child_frame_id = self.odom_frame
        t.transform.translation.x = float(x)
        t.transform.translation.y = float(y)
        t.transform.rotation.z = math.sin(th / 2.0)
        t.transform.rotation.w = math.cos(th / 2.0)
        self.tf_broadcaster.sendTransform(t)

    def wait_transform(self, target: str, source: str, stamp: rospy.Time):
        """The transform target <- source at ``stamp``, waiting (without blocking any
        callback) for it; None when it can no longer come (the newest transform between
        the two frames is more than ~tf_timeout past the stamp, in the data's own
        time, not the clock's: bags may stamp scans far from their clock), when the
        queue behind is full, or at shutdown."""
        while not (rospy.is_shutdown() or self.queue.closed):
            try:
                return self.tf_buffer.lookup_transform(target, source, stamp)
            except (tf2_ros.LookupException, tf2_ros.ConnectivityException,
                    tf2_ros.ExtrapolationException, tf2_ros.TransformException) as e:
                reason = str(e)
            try:
                newest = self.tf_buffer.get_latest_common_time(target, source)
                ahead = (newest - stamp).to_sec()
            except Exception:                # tf2 raises its own types: no data yet
                ahead = None
            # before the first odometry of the bag, or beyond tf_timeout behind its newest
            gone = ('past' in reason
                    or (ahead is not None and ahead > self.params.tf_timeout))
            if gone or self.queue.full():
                self.skipped_tf += 1
                rospy.logwarn_throttle(5.0, 'slam_gmapping: no transform %s -> %s at %.3f '
                                       '(%s): scan skipped (%d so far)', target, source,
                                       stamp.to_sec(), ('the newest is %.2f s later' % ahead
                                                        if ahead is not None else 'too old')
                                       if gone else 'the scan queue is full',
                                       self.skipped_tf)
                rospy.logdebug('slam_gmapping: %s', reason)
                return None
            self.queue.wait_event(_WAIT)
        return None

    def odom_pose(self, stamp: rospy.Time):
        """(x, y, yaw) of base_frame in odom_frame at ``stamp``, or None."""
        t = self.wait_transform(self.odom_frame, self.base_frame, stamp)
        if t is None:
            return None
        tr = t.transform.translation
        return np.array([tr.x, tr.y, yaw_from_quaternion(t.transform.rotation)])

    # ----------------------------------------------------------------- scans
    def init_laser(self, msg: LaserScan, frame: str) -> bool:
        """Takes the laser's mounting from tf and its beams from the first scan."""
        # the laser's mounting is fixed: the newest transform will do (a robot's
        # tf publishes it at its own rate, often after the first scans)
        t = self.wait_transform(self.base_frame, frame, rospy.Time(0))
        if t is None:
            return False
        rot = rotation_matrix(t.transform.rotation)
        if abs(rot[2, 2]) < 0.99:
            rospy.logwarn_throttle(5.0, 'slam_gmapping: laser frame %s is not level with %s '
                                   '(tilted %.1f deg); scans refused', frame, self.base_frame,
                                   math.degrees(math.acos(min(1.0, abs(rot[2, 2])))))
            return False
        n = len(msg.ranges)
        if n < 2 or not (math.isfinite(msg.angle_increment) and msg.angle_increment != 0):
            rospy.logwarn_throttle(5.0, 'slam_gmapping: scan with %d beams and angle_increment '
                                   '%r refused', n, msg.angle_increment)
            return False
        if not (math.isfinite(msg.range_max) and msg.range_max > max(0.0, msg.range_min)):
            rospy.logwarn_throttle(5.0, 'slam_gmapping: scan with range_min %r range_max %r '
                                   'refused', msg.range_min, msg.range_max)
            return False
        angles = msg.angle_min + msg.angle_increment * np.arange(n)
        tr = t.transform.translation
        geom = LaserGeometry(angles, (tr.x, tr.y), rot[:2, :2])
        self.slam.configure_laser(geom, max(0.0, float(msg.range_min)), float(msg.range_max))
        self.laser = (frame, n, msg.angle_min, msg.angle_max)
        rospy.loginfo('slam_gmapping: laser %s at (%.3f, %.3f) in %s%s, %d beams over '
                      '[%.3f, %.3f] rad, %.2f-%.2f m; maxRange %.2f maxUrange %.2f',
                      frame, tr.x, tr.y, self.base_frame,
                      ' (upside down)' if rot[2, 2] < 0 else '', n, msg.angle_min,
                      msg.angle_max, msg.range_min, msg.range_max, self.slam.max_range,
                      self.slam.max_urange)
        return True

    def compatible(self, msg: LaserScan, frame: str) -> bool:
        """True when ``msg`` has the first scan's frame, beam count and angle range."""
        lf, n, a0, a1 = self.laser
        if (len(msg.ranges) == n and frame == lf
                and abs(msg.angle_min - a0) < 1e-6 and abs(msg.angle_max - a1) < 1e-6):
            return True
        rospy.logwarn_throttle(5.0, 'slam_gmapping: scan refused: %d beams over [%.4f, %.4f] in '
                               '%s, the first scan had %d over [%.4f, %.4f] in %s',
                               len(msg.ranges), msg.angle_min, msg.angle_max, frame, n, a0, a1,
                               lf)
        return False

    def restart(self) -> None:
        """Forgets the map (the clock went back: a bag restarted)."""
        self.slam.reset()
        self.tf_buffer.clear()
        self.laser = None
        self.last_map_stamp = None
        with self._lock:
            self.map_to_odom = np.zeros(3)
            self._last_tf_stamp = None

    def on_scan(self, msg: LaserScan) -> None:
        """The subscriber's callback: queues the scan (never blocks)."""
        self.scans += 1
        if self.scans % self.params.throttle_scans:
            return
        if not self.queue.put(msg):
            rospy.logwarn_throttle(5.0, 'slam_gmapping: %d of %d scans dropped so far: %d '
                                   'waiting (~scan_queue) while the filter or tf is behind; '
                                   '%d integrated', self.queue.dropped, self.queue.put_count,
                                   len(self.queue), self.slam.count)

    def _work(self) -> None:
        """The worker: scans in order, each answered on ~lockstep when done."""
        while not self.queue.closed:
            msg = self.queue.get(_WAIT)
            if msg is None:
                continue
            try:
                self._on_scan(msg)
            except rospy.ROSInterruptException:
                return
            except Exception:              # one bad message must not stop the mapping
                rospy.logerr_throttle(5.0, 'slam_gmapping: scan %d failed:\n%s', self.scans,
                                      traceback.format_exc())
            if self.queue.closed or rospy.is_shutdown():
                return
            if self.params.tf_per_scan:
                self.publish_transform(stamp=msg.header.stamp)
            self.publish_scan_state(msg.header.stamp)
            self.lockstep.answer(msg.header.stamp)

    def _on_scan(self, msg: LaserScan) -> None:
        stamp = msg.header.stamp
        frame = strip_slash(msg.header.frame_id)
        if self.last_stamp is not None and stamp.to_sec() < self.last_stamp.to_sec() - 1.0:
            rospy.logwarn('slam_gmapping: time went back from %.2f to %.2f s: starting a new '
                          'map', self.last_stamp.to_sec(), stamp.to_sec())
            self.restart()
        self.last_stamp = stamp
        if self.laser is None:
            if not self.init_laser(msg, frame):
                return
        elif not self.compatible(msg, frame):
            return
        odom = self.odom_pose(stamp)
        if odom is None:
            return
        first = self.slam.count == 0
        self._integrated = False
        try:
            integrated = self.slam.process_scan(np.asarray(msg.ranges, dtype=float), odom,
                                                stamp.to_sec())
        except ValueError as e:
            rospy.logwarn_throttle(5.0, 'slam_gmapping: scan refused: %s', e)
            return
        if not integrated:
            return
        self._integrated = True
        with self._lock:
            self.map_to_odom = self.slam.map_to_odom()
        if first:
            rospy.loginfo('slam_gmapping: map started at odometry pose (%.3f, %.3f, %.3f)',
                          *odom)
        if not self.params.tf_per_scan:
            self.publish_transform()
        self.pub_entropy.publish(Float64(self.slam.entropy()))
        tm = self.slam.timing
        rospy.logdebug('slam_gmapping: scan %d integrated in %.0f ms, Neff %.1f, %d resamples, '
                       '%d of %d matched', self.slam.count, 1000 * tm.get('total', 0.0),
                       self.slam.neff, self.slam.resamples, self.slam.matched_last,
                       self.slam.n)
        if (self.last_map_stamp is None or (stamp - self.last_map_stamp).to_sec()
                >= self.params.map_update_interval):
            self.publish_map(stamp)
            self.last_map_stamp = stamp

    def publish_scan_state(self, stamp: rospy.Time) -> None:
        """The per-scan word for the lockstep's consumers (``~scan_state``): map -> odom
        as it is after the scan ``stamp``, the current /map's stamp, integrated or not."""
        m = slam_scan()
        m.header.stamp, m.header.frame_id = stamp, self.map_frame
        m.child_frame_id = self.odom_frame
        with self._lock:
            m.x, m.y, m.yaw = (float(v) for v in self.map_to_odom)
        m.map_stamp = self.last_map_stamp if self.last_map_stamp is not None else rospy.Time()
        m.integrated = self._integrated
        self._integrated = False
        self.pub_scan_state.publish(m)

    def publish_map(self, stamp: rospy.Time) -> None:
        """Publishes the best particle's map (its known area; by default ray-cast from
        its trajectory, as slam_gmapping's updateMap) on ``map`` and ``map_metadata``
        (latched)."""
        m = self.slam.occupancy_grid()
        info = MapMetaData()
        info.map_load_time = stamp
        info.resolution = m.resolution
        info.height, info.width = m.data.shape
        info.origin.position.x, info.origin.position.y = m.origin
        info.origin.orientation.w = 1.0
        grid = numpy_msg(OccupancyGrid)()
        grid.header.stamp = stamp
        grid.header.frame_id = self.map_frame
        grid.info = info
        grid.data = np.ascontiguousarray(m.data.reshape(-1))
        self.pub_map.publish(grid)
        self.pub_meta.publish(info)


def main() -> None:
    """Runs the node until shutdown; the worker ends with it (no wait left behind)."""
    rospy.init_node('slam_gmapping')
    node = SlamGMapping()
    rospy.spin()
    node.stop()
    node.worker.join(2.0)
    rospy.loginfo('slam_gmapping: %d scans received, %d integrated, %d dropped from the queue, '
                  '%d skipped without transform', node.scans, node.slam.count,
                  node.queue.dropped, node.skipped_tf)
