"""opencv: the report's QR marker detector node (executable ``qr_detector``, named ``opencv``).

Converts each camera image with cv_bridge, runs :class:`progetto_esame.perception.qr_detection.QRDetector`
(grey-scale, the report's fixed threshold 50, zbar; regions of interest and fallback
stages as configured) and publishes every decoded symbol. The first sighting of each
marker is logged at info level with the robot's pose.

Never falls behind the camera: the subscriber callback only stores the newest image
(:class:`LatestFrame`) and the node's main thread decodes whatever is newest when it
is free, so frames that arrived meanwhile are dropped, never queued. The subscriber
also has queue_size 1 and a 16 MB buff_size (one 1280x720 rgb8 image is 2.7 MB;
rospy's default 64 kB buffer is what makes a queue_size=1 image subscriber lag).

:ROS Publishers:
    ``~qr_data`` (std_msgs/String), i.e. ``/opencv/qr_data``: one message per decoded
    symbol, ``data`` = the symbol's text
:ROS Subscribers:
    ``my_robot/camera1/image_raw`` (sensor_msgs/Image): rgb8 expected; bgr8, rgba8,
    bgra8 and mono8 are converted, other encodings and empty or corrupt images are
    skipped with a throttled warning
    ``~pose_topic`` (progetto_esame/odom_msg, default ``/my_robot/odom``): read once,
    only when a marker is seen for the first time, for the log line
:ROS Parameters:
    ``~threshold`` (int, grey level, default 50: the report's),
    ``~stages`` (list or comma-separated string of binary, grid, rectified, upscaled,
    grey; default [binary, grid]), ``~roi`` (bool, default true: scan regions
    of interest rather than whole frames), ``~pose_topic`` (default /my_robot/odom),
    ``~pose_timeout`` (wall s to wait for a pose, default 0.5),
    ``~stats_period`` (wall s between throughput log lines, default 60; 0 = never)
"""
import threading
import time

import cv2
import numpy as np
import rospy
from sensor_msgs.msg import Image
from std_msgs.msg import String

from progetto_esame.perception.qr_detection import (
    DEFAULT_STAGES,
    REPORT_THRESHOLD,
    ImageFormatError,
    QRDetector,
    bytes_per_pixel,
    grey_image,
)


def grey_from_msg(msg, bridge):
    """The 8-bit grey image of a sensor_msgs/Image; :class:`ImageFormatError` (with the
    reason) for an encoding the detector does not take or an empty or corrupt image."""
    n = bytes_per_pixel(msg.encoding)
    if msg.width == 0 or msg.height == 0:
        raise ImageFormatError('empty %s image (%d x %d)' % (msg.encoding, msg.width, msg.height))
    row = msg.width * n
    if msg.step < row or len(msg.data) < msg.step * (msg.height - 1) + row:
        raise ImageFormatError('corrupt %s image: %d x %d with step %d needs %d bytes, has %d'
                               % (msg.encoding, msg.width, msg.height, msg.step,
                                  msg.step * (msg.height - 1) + row, len(msg.data)))
    try:
        if msg.step == row:
            array = bridge.imgmsg_to_cv2(msg, desired_encoding='passthrough')
        else:
            # padded rows: this cv_bridge (1.16) ignores step, so read them through strides
            array = np.ndarray(shape=(msg.height, msg.width, n), dtype=np.uint8,
                               buffer=bytes(msg.data) if isinstance(msg.data, list) else msg.data,
                               strides=(msg.step, n, 1))
    except Exception as e:   # CvBridgeError, TypeError from numpy on odd buffers
        raise ImageFormatError('cv_bridge could not convert the %s image: %s' % (msg.encoding, e))
    return grey_image(array, msg.encoding)


class LatestFrame:
    """A one-slot mailbox: ``put`` replaces what is there (counting it as dropped),
    ``take`` waits for and removes the newest item."""

    def __init__(self):
        self._cond = threading.Condition()
        self._item = None
        self.received = 0
        self.dropped = 0

    def put(self, item):
        """Stores ``item`` as the newest, dropping an older one not yet taken."""
        with self._cond:
            if self._item is not None:
                self.dropped += 1
            self._item = item
            self.received += 1
            self._cond.notify()

    def take(self, timeout=None):
        """The newest item, waiting up to ``timeout`` s (None: forever); None on timeout."""
        with self._cond:
            if self._item is None:
                self._cond.wait(timeout)
            item, self._item = self._item, None
            return item


def parse_stages(value):
    """The ``~stages`` parameter as a tuple of names: a list, or a string separated by
    commas or spaces."""
    if isinstance(value, str):
        value = value.replace(',', ' ').split()
    return tuple(str(v).strip() for v in value)


class QRDetectorNode:
    """Holds the detector, the subscriber, the publisher and the markers seen so far."""

    def __init__(self):
        gp = rospy.get_param
        threshold = gp('~threshold', REPORT_THRESHOLD)
        stages = gp('~stages', list(DEFAULT_STAGES))
        roi = gp('~roi', True)
        try:
            self.detector = QRDetector(threshold, parse_stages(stages), bool(roi))
        except (TypeError, ValueError) as e:
            rospy.logerr('opencv: bad parameters (~threshold %r, ~stages %r): %s; using the '
                         'defaults, threshold %d and stages %s', threshold, stages, e,
                         REPORT_THRESHOLD, list(DEFAULT_STAGES))
            self.detector = QRDetector(REPORT_THRESHOLD, DEFAULT_STAGES, bool(roi))
        self.pose_topic = gp('~pose_topic', '/my_robot/odom')
        self.pose_timeout = float(gp('~pose_timeout', 0.5))
        self.stats_period = float(gp('~stats_period', 60.0))
        from cv_bridge import CvBridge
        self.bridge = CvBridge()
        self.seen = set()
        self.frames = LatestFrame()
        self.processed = 0
        self.cpu_time = 0.0
        self.pub = rospy.Publisher('~qr_data', String, queue_size=20)
        self.sub = rospy.Subscriber('my_robot/camera1/image_raw', Image, self.frames.put,
                                    queue_size=1, buff_size=1 << 24, tcp_nodelay=True)
        rospy.loginfo('opencv: decoding %s (threshold %d, stages %s, %s), publishing on %s',
                      self.sub.resolved_name, self.detector.threshold,
                      list(self.detector.stages),
                      'regions of interest' if self.detector.roi else 'whole frames',
                      self.pub.resolved_name)

    def process(self, msg):
        """Decodes one image and publishes its symbols; a bad image is skipped with a warning."""
        t0 = time.thread_time()
        try:
            grey = grey_from_msg(msg, self.bridge)
            symbols = self.detector.detect_grey(grey)
        except ImageFormatError as e:
            # a new kind of problem is reported at once, a repeated one every 5 s
            rospy.logwarn_throttle_identical(
                5.0, 'opencv: skipped an image from %s: %s' % (self.sub.resolved_name, e))
            return []
        except Exception as e:   # zbar or OpenCV failing on one frame must not stop the node
            rospy.logerr_throttle_identical(5.0, 'opencv: decoding failed on an image (%s: %s); '
                                            'skipped' % (type(e).__name__, e))
            return []
        self.cpu_time += time.thread_time() - t0
        self.processed += 1
        for s in symbols:
            self.pub.publish(String(data=s.data))
            rospy.logdebug('opencv: %r at %s by stage %s', s.data, s.centre, s.stage)
            if s.data not in self.seen:
                self.seen.add(s.data)
                # the pose lookup waits for a message: not on the decoding thread
                threading.Thread(target=self.log_first_sighting, daemon=True,
                                 args=(s, msg.header.stamp.to_sec())).start()
        return symbols

    def log_first_sighting(self, symbol, stamp):
        """Logs a marker's first sighting with the robot's pose, when one can be had."""
        where = self.robot_pose()
        rospy.loginfo('opencv: marker %r found (first sighting, image of t = %.2f s, '
                      'stage %s, at pixel (%.0f, %.0f)); %s', symbol.data, stamp, symbol.stage,
                      symbol.centre[0], symbol.centre[1], where)

    def robot_pose(self):
        """A description of the robot's pose from one ``~pose_topic`` message, or why not."""
        if not self.pose_topic:
            return 'robot pose not asked for (~pose_topic empty)'
        try:
            from progetto_esame.msg import odom_msg
            m = rospy.wait_for_message(self.pose_topic, odom_msg, timeout=self.pose_timeout)
        except ImportError as e:
            return 'robot pose unknown (%s)' % e
        except rospy.ROSException:
            return 'robot pose unknown (no %s message within %.1f s)' % (self.pose_topic,
                                                                         self.pose_timeout)
        return 'robot at x %.2f m, y %.2f m, yaw %.2f rad (%s, t = %.2f s)' % (
            m.position.x, m.position.y, m.yaw, self.pose_topic, m.header.stamp.to_sec())

    def spin(self):
        """Decodes the newest image whenever there is one, until shutdown."""
        last_stats = time.monotonic()
        while not rospy.is_shutdown():
            msg = self.frames.take(timeout=0.2)
            if msg is not None:
                self.process(msg)
            now = time.monotonic()
            if self.stats_period > 0 and now - last_stats >= self.stats_period:
                last_stats = now
                rospy.loginfo('opencv: %d images received, %d decoded, %d dropped (a newer one '
                              'came first), %.1f ms CPU per image; markers seen: %s',
                              self.frames.received, self.processed, self.frames.dropped,
                              1e3 * self.cpu_time / max(self.processed, 1),
                              sorted(self.seen) or 'none')


def main():
    rospy.init_node('opencv')
    # one core: the pipeline's operations are small, and OpenCV's worker threads
    # would only compete with the simulator and the other nodes
    cv2.setNumThreads(1)
    QRDetectorNode().spin()
