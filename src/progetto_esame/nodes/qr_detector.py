"""opencv: the report's QR marker detector node (executable ``qr_detector``, named ``opencv``).

Converts each camera image with cv_bridge, runs :class:`progetto_esame.perception.detector.QRDetector`
and publishes every decoded symbol. The first sighting of each marker is logged at info
level with the robot's pose.

Never falls behind the camera: the subscriber callback only stores the newest image
(:class:`~progetto_esame.perception.detector.LatestFrame`) and the node's main thread
decodes whatever is newest when it is free, so frames that arrived meanwhile are
dropped, never queued. The subscriber also has queue_size 1 and a 16 MB buff_size (one
1280x720 rgb8 image is 2.7 MB; rospy's default 64 kB buffer is what makes a
queue_size=1 image subscriber lag).

:ROS Publishers:
    ``qr_data`` (std_msgs/String; launch/qr.launch remaps it to ``/opencv/qr_data``):
    one message per decoded symbol, ``data`` = the symbol's text
    ``~verdict`` (progetto_esame/qr_verdict): one per image, stamped with it, its
    decoded texts (empty: none), before the ``~lockstep`` answer
    ``~lockstep`` (std_msgs/Time): the stamp of each image answered (its symbols
    published, or none found, or skipped as unusable), for the bridge's lockstep
:ROS Subscribers:
    ``image`` (sensor_msgs/Image; remapped to ``/my_robot/camera1/image_raw``): rgb8
    expected; bgr8, rgba8, bgra8 and mono8 are converted, other encodings and empty or
    corrupt images are skipped with a throttled warning
    ``~pose_topic`` (progetto_esame/odom_msg, default ``/my_robot/odom``): read once,
    only when a marker is seen for the first time, for the log line
:ROS Parameters:
    :class:`progetto_esame.perception.detector.QRParams` (config/qr.yaml): ``~threshold``,
    ``~stages``, ``~roi``, ``~pose_topic``, ``~pose_timeout``, ``~stats_period``; a bad
    value is a fatal log line naming it, and exit
"""
import threading
import time

import cv2
import numpy as np
import rospy
from sensor_msgs.msg import Image
from std_msgs.msg import String

from progetto_esame.common.blas import limit_blas_threads
from progetto_esame.msg import qr_verdict
from progetto_esame.nodes.common import LockstepAnswer, read_params
from progetto_esame.perception.detector import LatestFrame, QRDetector, QRParams
from progetto_esame.perception.stages import (
    ImageFormatError,
    bytes_per_pixel,
    grey_image,
    zxing_available,
)


def grey_from_msg(msg, bridge):
    """The 8-bit grey image of a sensor_msgs/Image; :class:`ImageFormatError` (with the
    reason) for an encoding the detector does not take or an empty or corrupt image."""
    n = bytes_per_pixel(msg.encoding)
    if msg.width == 0 or msg.height == 0:
        raise ImageFormatError('empty %s image (%d x %d)' % (msg.encoding, msg.width, msg.height))
    row = msg.width * n
    if msg.step < row:
        raise ImageFormatError('corrupt %s image: its step (%d bytes a row) is narrower than '
                               'a row of %d pixels (%d bytes)'
                               % (msg.encoding, msg.step, msg.width, row))
    need = msg.step * (msg.height - 1) + row
    if len(msg.data) < need:
        raise ImageFormatError('corrupt %s image: %d x %d with step %d needs %d bytes, has %d'
                               % (msg.encoding, msg.width, msg.height, msg.step, need,
                                  len(msg.data)))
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


class QRDetectorNode:
    """Holds the detector, the subscriber, the publisher and the markers seen so far."""

    def __init__(self):
        p = read_params(QRParams, 'opencv')
        self.detector = QRDetector(p.threshold, p.stages, p.roi)
        self.pose_topic = p.pose_topic
        self.pose_timeout = p.pose_timeout
        self.stats_period = p.stats_period
        for stage in ('zxing', 'zoom'):
            if stage in p.stages and not zxing_available():
                rospy.logwarn('opencv: stage %s asked for but zxing-cpp is not installed '
                              '(scripts/setup.sh installs it from PyPI): it decodes nothing'
                              % stage)
        from cv_bridge import CvBridge
        self.bridge = CvBridge()
        self.seen = set()
        self.frames = LatestFrame()
        self.processed = 0
        self.cpu_time = 0.0
        self.pub = rospy.Publisher('qr_data', String, queue_size=20)
        # one per frame, marker or none, stamped with it (the lockstep's consumers)
        self.pub_verdict = rospy.Publisher('~verdict', qr_verdict, queue_size=100)
        self.lockstep = LockstepAnswer()
        self.sub = rospy.Subscriber('image', Image, self.frames.put,
                                    queue_size=1, buff_size=1 << 24, tcp_nodelay=True)
        rospy.loginfo('opencv: decoding %s (threshold %d, stages %s, %s), publishing on %s',
                      self.sub.resolved_name, self.detector.threshold,
                      list(self.detector.stages),
                      'regions of interest' if self.detector.roi else 'whole frames',
                      self.pub.resolved_name)

    def process(self, msg):
        """Decodes one image, publishes its symbols, then answers its stamp on ~lockstep
        (a bad image is skipped with a throttled warning, and answered too)."""
        t0 = time.thread_time()
        symbols = []
        try:
            grey = grey_from_msg(msg, self.bridge)
            symbols = self.detector.detect_grey(grey)
        except ImageFormatError as e:
            # a new kind of problem is reported at once, a repeated one every 5 s
            rospy.logwarn_throttle_identical(
                5.0, 'opencv: skipped an image from %s: %s' % (self.sub.resolved_name, e))
        except Exception as e:   # zbar or OpenCV failing on one frame must not stop the node
            rospy.logerr_throttle_identical(5.0, 'opencv: decoding failed on an image (%s: %s); '
                                            'skipped' % (type(e).__name__, e))
        else:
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
        v = qr_verdict(symbols=[s.data for s in symbols])
        v.header.stamp, v.header.frame_id = msg.header.stamp, msg.header.frame_id
        self.pub_verdict.publish(v)
        self.lockstep.answer(msg.header.stamp)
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

    def spin(self) -> None:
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


def main() -> None:
    rospy.init_node('opencv')
    # one core: the pipeline's operations are small, and OpenCV's worker threads
    # would only compete with the simulator and the other nodes
    cv2.setNumThreads(1)
    # and OpenBLAS on one thread: its workers busy-wait 25-60 ms of CPU after each of the
    # module grid's matrix-vector products (progetto_esame.common.blas)
    limit_blas_threads(1)
    QRDetectorNode().spin()
