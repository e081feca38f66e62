#!/usr/bin/env python3
"""Interrupting the mission's launch (SIGINT to roslaunch) mid-mission still leaves a
valid saved map of what was explored, and the planner reports the run as interrupted.

The test starts ``roslaunch progetto_esame mission.launch`` itself (on rostest's
master), lets the robot map for a while, sends SIGINT to roslaunch as a user's
Ctrl-C would, and checks the files it left.
"""
import json
import os
import shutil
import signal
import subprocess
import sys
import unittest

import rospy
import rostest
from nav_msgs.msg import OccupancyGrid, Odometry
from std_msgs.msg import String

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from helpers import Recorder, wait_for  # noqa: E402
from test_mission import read_pgm  # noqa: E402

from progetto_esame.common.map_io import load_map  # noqa: E402
from progetto_esame.common.world import load_world  # noqa: E402
from progetto_esame.evaluation.scoring import map_agreement  # noqa: E402

FOLDER = '/tmp/progetto_esame_test_mission_sigint'


class MissionSigint(unittest.TestCase):

    def test_sigint_saves_the_map(self):
        rospy.init_node('test_mission_sigint')
        shutil.rmtree(FOLDER, ignore_errors=True)
        maps = Recorder('/map', OccupancyGrid, keep=False)
        result = Recorder('/planner/result', String)
        gt = Recorder('/my_robot/ground_truth', Odometry, queue_size=100)
        launch = subprocess.Popen(
            ['roslaunch', 'progetto_esame', 'mission.launch', 'map_folder:=' + FOLDER],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            # mid-mission: on the way to room 3 with a few maps published
            self.assertTrue(wait_for(lambda: maps.count >= 3 and rospy.get_time() > 40.0, 600.0),
                            'no /map from the mission')
            self.assertEqual(result.count, 0, 'the mission ended by itself already')
            t_int = rospy.get_time()
            launch.send_signal(signal.SIGINT)
            self.assertEqual(launch.wait(timeout=90.0), 0)
        finally:
            if launch.poll() is None:
                launch.kill()
        yaml_path = os.path.join(FOLDER, 'map.yaml')
        self.assertTrue(os.path.isfile(yaml_path),
                        os.listdir(FOLDER) if os.path.isdir(FOLDER) else 'no folder')
        img = read_pgm(os.path.join(FOLDER, 'map.pgm'))
        grid = load_map(yaml_path)
        self.assertEqual(img.shape, grid.data.shape)
        path = [(m.pose.pose.position.x, m.pose.pose.position.y) for _, m in gt.snapshot()]
        self.assertGreater(len(path), 100, 'too little ground truth to score the map')
        ag = map_agreement(grid.data, grid.resolution, grid.origin[:2], load_world(), path)
        rospy.loginfo('test: map saved on SIGINT at t = %.1f s (recall over the walls in view '
                      'of the true path): %s', t_int, ag)
        # tolerances as test_mission.py's, measured in docs/testing.md
        self.assertGreaterEqual(ag.precision, 0.90)
        self.assertGreaterEqual(ag.recall, 0.85)
        if result.count:             # caught before the planner went away
            r = json.loads(result.last.data)
            self.assertEqual(r['outcome'], 'interrupted')
            self.assertEqual(r['map_path'], yaml_path)


if __name__ == '__main__':
    rostest.rosrun('progetto_esame', 'test_mission_sigint', MissionSigint)
