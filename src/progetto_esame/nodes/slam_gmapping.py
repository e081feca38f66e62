"""slam_gmapping: laser SLAM with a Rao-Blackwellized particle filter, a drop-in for ROS's.

The filter is :mod:`progetto_esame.slam` (numpy); this node feeds it each laser
scan with the odometry pose of the robot at the scan's stamp, read from tf
(``odom_frame -> base_frame``), and the laser's mounting (``base_frame -> laser``,
from robot_state_publisher's /tf_static), as slam_gmapping does. The particles
start at the first odometry pose, so the map frame is the odometry frame at start
(in this project odom starts at the world's start pose: map = world).

Beams reported as +inf (no return) clear free space up to min(range_max,
maxUrange) (ROS's node drops them, so such a laser never clears anything:
``~clear_no_return false`` restores that). Scans whose beam count or angle range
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
    ``~tf_delay`` s ahead so lookups at scan time succeed
:ROS Subscribers:
    ``scan`` (sensor_msgs/LaserScan; remap it), ``/tf``, ``/tf_static``
:ROS Parameters:
    slam_gmapping's, with its defaults: ``~particles`` 30, ``~srr`` 0.1, ``~srt`` 0.2,
    ``~str`` 0.1, ``~stt`` 0.2, ``~linearUpdate`` 1.0, ``~angularUpdate`` 0.5,
    ``~temporalUpdate`` -1, ``~resampleThreshold`` 0.5, ``~maxRange`` and ``~maxUrange``
    (default from the scan's range_max), ``~sigma`` 0.05, ``~kernelSize`` 1,
    ``~lstep`` 0.05, ``~astep`` 0.05, ``~iterations`` 5, ``~lsigma`` 0.075,
    ``~ogain`` 3.0, ``~lskip`` 0, ``~minimumScore`` 0, ``~xmin ~ymin`` -100,
    ``~xmax ~ymax`` 100, ``~delta`` 0.05, ``~occ_thresh`` 0.25, ``~throttle_scans`` 1,
    ``~base_frame`` base_link, ``~odom_frame`` odom, ``~map_frame`` map,
    ``~map_update_interval`` 5.0 (s), ``~transform_publish_period`` 0.05 (s, 0: never),
    ``~tf_delay`` (s, default transform_publish_period); accepted and unused:
    ``~llsamplerange ~llsamplestep ~lasamplerange ~lasamplestep`` (gmapping's
    likelihood sampling, off in its code too). Extensions: ``~clear_no_return`` true,
    ``~icp_iterations`` 10 (least-squares steps after each match; 0: gmapping's climb
    alone), ``~odom_prior_xy`` 0.005 and ``~odom_prior_theta`` 0 (m, rad: stds of the
    odometry prior in those steps; 0: none), ``~tf_timeout`` 0.2 (s to wait for a
    transform), ``~seed`` (random seed, -1: random).
"""
import math
import threading
import traceback

import numpy as np
import rospy
import tf2_ros
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import MapMetaData, OccupancyGrid
from rospy.numpy_msg import numpy_msg
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Float64

from progetto_esame.common.geometry import yaw_from_quaternion
from progetto_esame.slam import GMappingParams, GridSlamProcessor, LaserGeometry, ParamError

_INTS = ('particles', 'kernelSize', 'iterations', 'lskip', 'icp_iterations')
_UNUSED = ('llsamplerange', 'llsamplestep', 'lasamplerange', 'lasamplestep')


def read_params(get=rospy.get_param):
    """GMappingParams from the private parameters (slam_gmapping's names and defaults)."""
    defaults = GMappingParams()
    values = {}
    for name in GMappingParams.names():
        key = '~' + name
        default = getattr(defaults, name)
        if not rospy.has_param(key):
            continue
        v = get(key, default)
        if name in _INTS:
            if isinstance(v, float) and v.is_integer():
                v = int(v)
        elif name == 'clear_no_return':
            if not isinstance(v, bool):
                raise ParamError('clear_no_return must be true or false, got %r' % (v,))
        elif isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        values[name] = v
    return GMappingParams(**values).validate()



def rotation_matrix(q):
    """3 x 3 rotation matrix of a geometry_msgs quaternion."""
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


class SlamGMapping:
    """Holds the filter, the tf buffer and the publishers; one callback per scan."""

    def __init__(self):
        gp = rospy.get_param
        try:
            self.params = read_params()
        except (ParamError, TypeError) as e:
            rospy.logfatal('slam_gmapping: bad parameter: %s', e)
            raise SystemExit(1)
        for name in _UNUSED:
            if rospy.has_param('~' + name):
                rospy.loginfo('slam_gmapping: ~%s is accepted but unused (as in gmapping)', name)
        self.base_frame = str(gp('~base_frame', 'base_link'))
        self.odom_frame = str(gp('~odom_frame', 'odom'))
        self.map_frame = str(gp('~map_frame', 'map'))
        self.map_update_interval = float(gp('~map_update_interval', 5.0))
        self.transform_publish_period = float(gp('~transform_publish_period', 0.05))
        self.tf_delay = float(gp('~tf_delay', self.transform_publish_period))
        self.tf_timeout = float(gp('~tf_timeout', 0.2))
        self.throttle_scans = max(1, int(gp('~throttle_scans', 1)))
        seed = int(gp('~seed', -1))
        self.seed = None if seed < 0 else seed
        self.slam = GridSlamProcessor(self.params, seed=self.seed)

        self.tf_buffer = tf2_ros.Buffer(rospy.Duration(30.0))
        self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)
        self.tf_broadcaster = tf2_ros.TransformBroadcaster()
        # numpy_msg: the int8 cells are serialised straight from the array (a 4000 x 4000
        # map at slam_gmapping's default +-100 m would take seconds as a list)
        self.pub_map = rospy.Publisher('map', numpy_msg(OccupancyGrid), queue_size=1, latch=True)
        self.pub_meta = rospy.Publisher('map_metadata', MapMetaData, queue_size=1, latch=True)
        self.pub_entropy = rospy.Publisher('~entropy', Float64, queue_size=10)

        self._lock = threading.Lock()
        self.map_to_odom = np.zeros(3)
        self._last_tf_stamp = None
        self.laser = None                # (frame, n, angle_min, angle_max) of the first scan
        self.scans = 0
        self.last_stamp = None
        self.last_map_stamp = None
        p = self.params
        rospy.loginfo('slam_gmapping: %d particles, srr %g srt %g str %g stt %g, update every '
                      '%g m / %g rad, minimumScore %g, maxUrange %s maxRange %s, map x [%g, %g] '
                      'y [%g, %g] at %g m, frames %s -> %s -> %s', p.particles, p.srr, p.srt,
                      p.str, p.stt, p.linearUpdate, p.angularUpdate, p.minimumScore,
                      p.maxUrange, p.maxRange, p.xmin, p.xmax, p.ymin, p.ymax, p.delta,
                      self.map_frame, self.odom_frame, self.base_frame)
        self.sub = rospy.Subscriber('scan', LaserScan, self.on_scan, queue_size=1,
                                    buff_size=1 << 20)
        if self.transform_publish_period > 0:
            self.timer = rospy.Timer(rospy.Duration(self.transform_publish_period),
                                     self.publish_transform)

    # ------------------------------------------------------------------ tf
    def publish_transform(self, _event=None):
        """Broadcasts map -> odom, future-dated by tf_delay like gmapping's."""
        with self._lock:
            x, y, th = self.map_to_odom
        t = TransformStamped()
        try:
            t.header.stamp = rospy.Time.now() + rospy.Duration(self.tf_delay)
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

    def _lookup(self, target, source, stamp):
        try:
            return self.tf_buffer.lookup_transform(target, source, stamp,
                                                   rospy.Duration(self.tf_timeout))
        except (tf2_ros.LookupException, tf2_ros.ConnectivityException,
                tf2_ros.ExtrapolationException, tf2_ros.TransformException) as e:
            rospy.logwarn_throttle(5.0, 'slam_gmapping: no transform %s -> %s at %.3f: %s; '
                                   'scan skipped', target, source, stamp.to_sec(), e)
            return None

    def odom_pose(self, stamp):
        """(x, y, yaw) of base_frame in odom_frame at ``stamp``, or None."""
        t = self._lookup(self.odom_frame, self.base_frame, stamp)
        if t is None:
            return None
        tr = t.transform.translation
        return np.array([tr.x, tr.y, yaw_from_quaternion(t.transform.rotation)])

    # ----------------------------------------------------------------- scans
    def init_laser(self, msg):
        """Takes the laser's mounting from tf and its beams from the first scan."""
        t = self._lookup(self.base_frame, msg.header.frame_id, msg.header.stamp)
        if t is None:
            return False
        rot = rotation_matrix(t.transform.rotation)
        if abs(rot[2, 2]) < 0.99:
            rospy.logwarn_throttle(5.0, 'slam_gmapping: laser frame %s is not level with %s '
                                   '(tilted %.1f deg); scans refused', msg.header.frame_id,
                                   self.base_frame, math.degrees(math.acos(min(1.0, abs(rot[2, 2])))))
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
        self.laser = (msg.header.frame_id, n, msg.angle_min, msg.angle_max)
        rospy.loginfo('slam_gmapping: laser %s at (%.3f, %.3f) in %s%s, %d beams over '
                      '[%.3f, %.3f] rad, %.2f-%.2f m; maxRange %.2f maxUrange %.2f',
                      msg.header.frame_id, tr.x, tr.y, self.base_frame,
                      ' (upside down)' if rot[2, 2] < 0 else '', n, msg.angle_min,
                      msg.angle_max, msg.range_min, msg.range_max, self.slam.max_range,
                      self.slam.max_urange)
        return True

    def compatible(self, msg):
        """True when ``msg`` has the first scan's frame, beam count and angle range."""
        frame, n, a0, a1 = self.laser
        if (len(msg.ranges) == n and msg.header.frame_id == frame
                and abs(msg.angle_min - a0) < 1e-6 and abs(msg.angle_max - a1) < 1e-6):
            return True
        rospy.logwarn_throttle(5.0, 'slam_gmapping: scan refused: %d beams over [%.4f, %.4f] in '
                               '%s, the first scan had %d over [%.4f, %.4f] in %s',
                               len(msg.ranges), msg.angle_min, msg.angle_max,
                               msg.header.frame_id, n, a0, a1, frame)
        return False

    def restart(self):
        """Forgets the map (the clock went back: a bag restarted)."""
        self.slam.reset()
        self.tf_buffer.clear()
        self.laser = None
        self.last_map_stamp = None
        with self._lock:
            self.map_to_odom = np.zeros(3)
            self._last_tf_stamp = None

    def on_scan(self, msg):
        try:
            self._on_scan(msg)
        except Exception:                  # one bad message must not stop the mapping
            rospy.logerr_throttle(5.0, 'slam_gmapping: scan %d failed:\n%s', self.scans,
                                  traceback.format_exc())

    def _on_scan(self, msg):
        self.scans += 1
        if self.scans % self.throttle_scans:
            return
        stamp = msg.header.stamp
        if self.last_stamp is not None and stamp.to_sec() < self.last_stamp.to_sec() - 1.0:
            rospy.logwarn('slam_gmapping: time went back from %.2f to %.2f s: starting a new '
                          'map', self.last_stamp.to_sec(), stamp.to_sec())
            self.restart()
        self.last_stamp = stamp
        if self.laser is None:
            if not self.init_laser(msg):
                return
        elif not self.compatible(msg):
            return
        odom = self.odom_pose(stamp)
        if odom is None:
            return
        first = self.slam.count == 0
        try:
            integrated = self.slam.process_scan(np.asarray(msg.ranges, dtype=float), odom,
                                                stamp.to_sec())
        except ValueError as e:
            rospy.logwarn_throttle(5.0, 'slam_gmapping: scan refused: %s', e)
            return
        if not integrated:
            return
        with self._lock:
            self.map_to_odom = self.slam.map_to_odom()
        if first:
            rospy.loginfo('slam_gmapping: map started at odometry pose (%.3f, %.3f, %.3f)',
                          *odom)
            self.publish_transform()
        self.pub_entropy.publish(Float64(self.slam.entropy()))
        tm = self.slam.timing
        rospy.logdebug('slam_gmapping: scan %d integrated in %.0f ms, Neff %.1f, %d resamples, '
                       '%d of %d matched', self.slam.count, 1000 * tm.get('total', 0.0),
                       self.slam.neff, self.slam.resamples, self.slam.matched_last,
                       self.slam.n)
        if (self.last_map_stamp is None
                or (stamp - self.last_map_stamp).to_sec() >= self.map_update_interval):
            self.publish_map(stamp)
            self.last_map_stamp = stamp

    def publish_map(self, stamp):
        """Publishes the best particle's map on ``map`` and ``map_metadata`` (latched)."""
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


def main():
    rospy.init_node('slam_gmapping')
    SlamGMapping()
    rospy.spin()
