#!/usr/bin/env python3
"""rostest of the whole mission (mission.launch): what the planner reports, where the
robot really went, the saved map files and their agreement with the true world.

Private params (from the .test file): ``~expect_outcome`` (found / not_found),
``~expect_rooms`` (room names in order), ``~expect_markers`` (ids that must be seen),
``~home`` ([x, y]: where the robot started), ``~home_tolerance`` (m),
``~map_folder``, ``~min_precision``, ``~min_recall`` (recall over the true wall
surface a laser saw from the robot's true path), ``~min_room_coverage`` (share of each
explored room's true free cells the map knows as free), ``~timeout`` (wall s),
``~goal_change`` ([x, y, t]: ``rosparam set /x_f /y_f`` at sim time t),
``~expect_user_area`` (bool: the changed goal must be explored), ``~world`` (the
world file the mission ran in; default the package's).
"""
import json
import math
import os
import subprocess
import sys
import unittest

import numpy as np
import rospy
import rostest
import yaml
from nav_msgs.msg import Odometry
from std_msgs.msg import String, UInt32

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from helpers import Recorder, wait_clock, wait_for  # noqa: E402

from progetto_esame.common.world import default_world_path, load_world  # noqa: E402
from progetto_esame.evaluation.scoring import map_agreement, room_coverage, truth_grid  # noqa: E402


def read_pgm(path):
    """A binary PGM (P5, maxval 255) as rows top first, read independently of map_io."""
    with open(path, 'rb') as f:
        data = f.read()
    fields, pos = [], 0
    while len(fields) < 4:                       # magic, width, height, maxval (comments allowed)
        while data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b'#':
            pos = data.index(b'\n', pos) + 1
            continue
        end = pos
        while not data[end:end + 1].isspace():
            end += 1
        fields.append(data[pos:end])
        pos = end
    assert fields[0] == b'P5', 'not a binary PGM: %r' % fields[0]
    w, h, maxval = int(fields[1]), int(fields[2]), int(fields[3])
    assert maxval == 255, maxval
    pixels = np.frombuffer(data[pos + 1:pos + 1 + w * h], np.uint8)
    assert pixels.size == w * h, 'truncated PGM'
    return pixels.reshape(h, w)


class MissionTest(unittest.TestCase):
    result = None

    @classmethod
    def setUpClass(cls):
        rospy.init_node('test_mission')
        gp = rospy.get_param
        cls.world = load_world(gp('~world', default_world_path()))
        cls.timeout = float(gp('~timeout', 1500.0))
        cls.gt = Recorder('/my_robot/ground_truth', Odometry, queue_size=100)
        cls.contacts = Recorder('/my_robot/collisions', UInt32)
        cls.status = Recorder('/planner/status', String)
        cls.res = Recorder('/planner/result', String)
        assert wait_clock(120.0), 'no /clock'
        change = gp('~goal_change', None)
        if change:
            x, y, t = change
            wait_for(lambda: rospy.get_time() >= t, cls.timeout)
            rospy.loginfo('test: rosparam set /x_f %s /y_f %s at t = %.1f s', x, y, rospy.get_time())
            subprocess.check_call(['rosparam', 'set', '/x_f', str(x)])
            subprocess.check_call(['rosparam', 'set', '/y_f', str(y)])
        wait_for(lambda: cls.res.count > 0, cls.timeout, poll=0.5)
        if cls.res.count:
            cls.result = json.loads(cls.res.last.data)
            rospy.loginfo('test: mission result %s', cls.res.last.data)

    def setUp(self):
        self.assertIsNotNone(self.result, 'the planner published no result within %.0f s'
                             % self.timeout)

    def test_outcome_rooms_and_markers(self):
        r = self.result
        self.assertEqual(r['outcome'], rospy.get_param('~expect_outcome'))
        names = [v['name'] for v in r['rooms_visited'] if not v['name'].startswith('user_area')]
        self.assertEqual(names, list(rospy.get_param('~expect_rooms')))
        seen = [m['id'] for m in r['markers']]
        for mk in rospy.get_param('~expect_markers', []):
            self.assertIn(mk, seen)
        for mk in seen:                              # only real markers
            self.assertIn(mk, [m.id for m in self.world.markers])
        if rospy.get_param('~expect_user_area', False):
            users = [v for v in r['rooms_visited'] if v['name'].startswith('user_area')]
            self.assertTrue(users, 'the goal set with rosparam was not explored')
            gx, gy, gt = rospy.get_param('~goal_change')
            self.assertAlmostEqual(users[0]['x'], gx, places=3)
            self.assertAlmostEqual(users[0]['y'], gy, places=3)
            i = r['rooms_visited'].index(users[0])
            if i > 0:                                # the area it interrupted says so
                self.assertEqual(r['rooms_visited'][i - 1]['result'], 'interrupted by the user')
            after = [v['name'] for v in r['rooms_visited']]
            self.assertGreater(len(after) - after.index(users[0]['name']), 1,
                               'the mission did not carry on after the user area')

    def test_back_home(self):
        self.assertTrue(self.result['home_reached'])
        t, last = self.gt.snapshot()[-1]
        hx, hy = rospy.get_param('~home')
        d = math.hypot(last.pose.pose.position.x - hx, last.pose.pose.position.y - hy)
        rospy.loginfo('test: the robot ended %.3f m from its start', d)
        self.assertLess(d, float(rospy.get_param('~home_tolerance', 0.3)))

    def test_no_contacts(self):
        self.assertEqual(self.contacts.last.data, 0)

    def test_map_files_valid_and_true(self):
        yaml_path = self.result['map_path']
        self.assertTrue(yaml_path, 'no map saved')
        self.assertEqual(os.path.dirname(yaml_path), rospy.get_param('~map_folder'))
        with open(yaml_path) as f:
            meta = yaml.safe_load(f)
        for key in ('image', 'resolution', 'origin', 'negate', 'occupied_thresh', 'free_thresh'):
            self.assertIn(key, meta)
        self.assertEqual(meta['negate'], 0)
        self.assertEqual(len(meta['origin']), 3)
        img = read_pgm(os.path.join(os.path.dirname(yaml_path), meta['image']))
        self.assertTrue(set(np.unique(img)) <= {0, 205, 254}, np.unique(img))
        # map_server's trinary reading: p = (255 - v) / 255 against the thresholds
        p = (255.0 - img[::-1]) / 255.0
        data = np.where(p > meta['occupied_thresh'], 100, np.where(p < meta['free_thresh'], 0, -1))
        res, origin = meta['resolution'], meta['origin'][:2]
        path = [(m.pose.pose.position.x, m.pose.pose.position.y) for _, m in self.gt.snapshot()]
        self.assertGreater(len(path), 100, 'too little ground truth to score the map')
        truth = truth_grid(self.world, res, origin, data.shape)
        ag = map_agreement(data, res, origin, self.world, path, truth=truth)
        rospy.loginfo('test: saved map vs the true world (recall over the walls in view of the '
                      'true path): %s', ag)
        # the defaults come from measured runs: docs/testing.md
        self.assertGreaterEqual(ag.precision, float(rospy.get_param('~min_precision', 0.90)))
        self.assertGreaterEqual(ag.recall, float(rospy.get_param('~min_recall', 0.85)))
        # every room the robot explored is on the map
        min_cov = float(rospy.get_param('~min_room_coverage', 0.75))
        rooms = {r.name: r for r in self.world.rooms}
        covered = {}
        for v in self.result['rooms_visited']:
            if v['name'] in rooms:
                covered[v['name']] = room_coverage(data, res, origin, self.world, rooms[v['name']],
                                                   truth=truth)
        rospy.loginfo('test: room coverage (true free cells known free): %s',
                      ', '.join('%s %.3f' % kv for kv in covered.items()))
        self.assertTrue(covered, 'no room of the world explored')
        for name, cov in covered.items():
            self.assertGreaterEqual(cov, min_cov, 'room %s: %.3f of its free cells mapped'
                                    % (name, cov))


if __name__ == '__main__':
    rostest.rosrun('progetto_esame', 'test_mission', MissionTest)
