#!/usr/bin/env python3
"""rviz with config/mission.rviz draws the SLAM map: a screenshot under Xvfb.

Starts Xvfb on a free display and rviz on it while the mission runs, waits for a
few /map messages, grabs the screen (ImageMagick's ``import``) and checks the 3D
view: without a map it is rviz's dark background with grid lines; with one, the
known free cells are drawn light. The screenshot is kept in the test results.
"""
import os
import shutil
import subprocess
import sys
import time
import unittest

import numpy as np
import rospy
import rostest
from nav_msgs.msg import OccupancyGrid

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import cv2  # noqa: E402
from helpers import Recorder, wait_clock, wait_for  # noqa: E402


def free_display():
    """A display number no X server holds."""
    for n in range(90, 140):
        if not os.path.exists('/tmp/.X%d-lock' % n) and not os.path.exists('/tmp/.X11-unix/X%d' % n):
            return n
    raise RuntimeError('no free X display')


class RvizScreenshot(unittest.TestCase):

    def test_map_is_drawn(self):
        rospy.init_node('test_rviz')
        out = rospy.get_param('~screenshot', '/tmp/progetto_esame_rviz.png')
        maps = Recorder('/map', OccupancyGrid, keep=False)
        self.assertTrue(wait_clock(120.0))
        n = free_display()
        env = dict(os.environ, DISPLAY=':%d' % n)
        xvfb = subprocess.Popen(['Xvfb', ':%d' % n, '-screen', '0', '1280x800x24', '-nolisten', 'tcp'],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        rviz = None
        try:
            time.sleep(2.0)
            self.assertIsNone(xvfb.poll(), 'Xvfb did not start')
            config = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..',
                                  'config', 'mission.rviz')
            rviz = subprocess.Popen(['rviz', '-d', config, '__name:=rviz_under_test'], env=env,
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            self.assertTrue(wait_for(lambda: maps.count >= 3, 600.0), 'no /map published')
            time.sleep(10.0)                      # rviz draws at 15 fps; give it a few frames
            self.assertIsNone(rviz.poll(), 'rviz died')
            subprocess.check_call(['import', '-window', 'root', out], env=env)
        finally:
            for p in (rviz, xvfb):
                if p is not None and p.poll() is None:
                    p.terminate()
                    try:
                        p.wait(10)
                    except subprocess.TimeoutExpired:
                        p.kill()
        img = cv2.imread(out)
        self.assertIsNotNone(img, 'no screenshot')
        h, w = img.shape[:2]
        grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        # the 3D view is right of the docked panels (about a third of the width)
        view = grey[int(0.1 * h):int(0.95 * h), int(0.3 * w):int(0.98 * w)]
        light = float((view > 200).mean())
        levels = len(np.unique(view))
        rospy.loginfo('test: screenshot %s: %.1f %% of the 3D view light, %d grey levels',
                      out, 100 * light, levels)
        results = os.environ.get('ROS_TEST_RESULTS_DIR')
        if results:
            shutil.copy(out, os.path.join(results, 'rviz_mission.png'))
        self.assertGreater(light, 0.03, 'the map is not drawn (the view is dark)')
        self.assertGreater(levels, 10)


if __name__ == '__main__':
    rostest.rosrun('progetto_esame', 'test_rviz', RvizScreenshot)
