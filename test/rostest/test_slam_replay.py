#!/usr/bin/env python3
"""rostest: the offline replay tool on a real log, scored against its reference.

Converts the first scans of the orebro CARMEN log (``carmen_to_bag.py --seed 0``:
odometry with drift), runs ``slam_gmapping_replay --seed 0 --max_scans 120`` with
gmapping's defaults, checks its outputs (map_server pair, one trajectory row per
integrated scan) and scores them with ``slam_score.py``: the SLAM trajectory must be
far nearer the reference than the bag's odometry.

Tolerance: with the motion noise drawn at every scan as gmapping does (session 6),
filter seeds 0-5 give ATE RMS 0.191, 0.647, 0.217, 0.133, 2.94, 0.192 m, map precision
0.471, 0.310, 0.389, 0.640, 0.309, 0.467 (converging seeds 0.39-0.64, the two astray
0.31). Before, with the motion model's cross terms as motionmodel.cpp (commit 0349404),
filter seeds 0-5 on these 120 scans give ATE RMS 0.147, 0.186, 2.13, 0.347, 2.07,
0.380 m against the odometry's 1.65 m, map precision 0.477, 0.509, 0.351, 0.408,
0.333, 0.466: the converging seeds 0.41-0.51, the two that went astray 0.33-0.35.
(Before that fix: seeds 0-3 0.118, 4.32, 0.061, 4.77 m, precision 0.533, 0.342,
0.653, 0.322; the former bound 0.5 was seed 0's 0.533 then.) The spread over seeds
is gmapping's along-corridor ambiguity (docs/slam.md, test_gmapping_matcher.py);
seed 0 is asserted under 0.3 m, about the spread of the converging seeds, and its
map's precision above 0.4, the converging seeds' lowest (the diverging seeds' maps
are below it; C++'s defaults on the whole log: 0.315).
"""
import csv
import json
import os
import shutil
import subprocess
import tempfile
import unittest

import rostest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SHARED = next((p for p in (os.path.join(ROOT, '..', '..', 'shared'), '/work/shared')
               if os.path.isdir(os.path.join(p, 'tools'))), None)
PY = '/usr/bin/python3'
SCANS = 120


@unittest.skipIf(SHARED is None, 'shared data/tools not found')
class TestSlamReplay(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix='test_slam_replay_')
        cls.bag = os.path.join(cls.dir, 'orebro.bag')
        cls.poses = os.path.join(cls.dir, 'orebro_poses.csv')
        subprocess.run([PY, os.path.join(SHARED, 'tools', 'carmen_to_bag.py'),
                        os.path.join(SHARED, 'data', 'slam', 'orebro-corrected.log.gz'),
                        cls.bag, '--poses', cls.poses, '--seed', '0'], check=True,
                       stdout=subprocess.DEVNULL)
        cls.prefix = os.path.join(cls.dir, 'map')
        cls.traj = os.path.join(cls.dir, 'trajectory.csv')
        cls.replay = subprocess.run(['rosrun', 'progetto_esame', 'slam_gmapping_replay',
                                  '--bag_filename', cls.bag, '--scan_topic', '/scan',
                                  '--seed', '0', '--map_file', cls.prefix,
                                  '--trajectory_file', cls.traj, '--no_master',
                                  '--max_scans', str(SCANS)],
                                 capture_output=True, text=True, timeout=500)
        out = subprocess.run([PY, os.path.join(SHARED, 'tools', 'slam_score.py'), '--bag',
                              cls.bag, '--poses', cls.poses, '--map', cls.prefix + '.yaml',
                              '--trajectory', cls.traj], capture_output=True, text=True,
                             timeout=500).stdout
        cls.score = json.loads(out[out.index('{'):]) if '{' in out else {}

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir, ignore_errors=True)

    def test_outputs(self):
        self.assertEqual(self.replay.returncode, 0, self.replay.stderr[-800:])
        self.assertTrue(os.path.exists(self.prefix + '.yaml'))
        self.assertTrue(os.path.exists(self.prefix + '.pgm'))
        with open(self.traj) as f:
            rows = list(csv.reader(f))
        self.assertEqual(rows[0], ['stamp', 'x', 'y', 'theta'])
        self.assertIn('%d scans, %d integrated' % (SCANS, len(rows) - 1), self.replay.stdout)

    def test_against_the_reference(self):
        ate, odom = self.score['ate'], self.score['odom_ate']
        self.assertGreater(odom['rms_m'], 1.0)                # the odometry drifts
        self.assertLess(ate['rms_m'], 0.3, self.score)
        # converging filter seeds 0.41-0.51, diverging 0.33-0.35 (module docstring)
        self.assertGreater(self.score['precision'], 0.4, self.score)


if __name__ == '__main__':
    rostest.rosrun('progetto_esame', 'test_slam_replay', TestSlamReplay)
