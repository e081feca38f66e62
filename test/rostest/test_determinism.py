#!/usr/bin/env python3
"""rostest: the same seed gives the same mission, quiet and beside a CPU hog.

Runs ``mission.launch`` twice (its own roscore on a free port each time, so the two
runs share nothing), the second with ``~hog_processes`` busy loops started by this
test; each run's result is collected by tools/mission_summary.py --json and its
control wheel speeds recorded with rosbag. The issue's criteria: same outcome,
rooms and marker ids, marker times within 0.5 s, same contacts, saved map
precision within 0.005. How far the wheel speeds agree is logged (the first stamp
where they differ, if any).

:ROS Parameters:
    ``~wanted_marker``, ``~rooms``, ``~seed``, ``~real_time_factor`` (0), ``~profile``
    (fast), ``~hog_processes`` (2), ``~mission_timeout`` (wall s per run),
    ``~folder`` (maps and bags).
"""
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import unittest

import rosbag
import rosgraph
import rospy
import rostest

from progetto_esame.common.map_io import load_map
from progetto_esame.common.paths import package_path
from progetto_esame.common.world import default_world_path, load_world
from progetto_esame.evaluation.scoring import map_agreement

#: every node's output that feeds back, compared message by message between the runs
COMPARED = ('/control/wheel_speeds', '/planner/cmd_stamped', '/opencv/verdict',
            '/slam_gmapping/scan_state', '/map')
MARKER_DT = 0.5          # s: the tolerance on the marker times
PRECISION_DELTA = 0.005  # the tolerance on the saved map's precision


def free_port():
    with socket.socket() as s:
        s.bind(('localhost', 0))
        return s.getsockname()[1]


def wait_master(uri, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            rosgraph.Master('/determinism_probe', master_uri=uri).getPid()
            return True
        except Exception:  # noqa: BLE001 (not up yet)
            time.sleep(0.2)
    return False


def stop(proc, sig=signal.SIGINT, timeout=30.0):
    if proc is None or proc.poll() is not None:
        return
    proc.send_signal(sig)
    try:
        proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def run_mission(name, folder, hogs, gp):
    """One mission on its own master; returns the collected dict (result, contacts,
    wall_s, cpu, bag path, map agreement)."""
    out = os.path.join(folder, name)
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    port = free_port()
    uri = 'http://localhost:%d' % port
    env = dict(os.environ, ROS_MASTER_URI=uri)
    procs = []
    core = subprocess.Popen(['roscore', '-p', str(port)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    hog = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(hogs)]
    try:
        assert wait_master(uri, 60.0), 'roscore on port %d did not start' % port
        rooms = '[%s]' % ', '.join(gp('~rooms'))
        launch = subprocess.Popen(
            ['roslaunch', 'progetto_esame', 'mission.launch',
             'wanted_marker:=%s' % gp('~wanted_marker'), 'rooms:=%s' % rooms,
             'seed:=%d' % int(gp('~seed', 0)), 'map_folder:=%s' % out,
             'profile:=%s' % gp('~profile', 'fast'),
             'real_time_factor:=%s' % gp('~real_time_factor', 0)],
            env=env, stdout=open(os.path.join(out, 'launch.log'), 'w'),
            stderr=subprocess.STDOUT)
        procs.append(launch)
        bag = os.path.join(out, 'run.bag')
        rec = subprocess.Popen(['rosbag', 'record', '-O', bag] + list(COMPARED) +
                               ['/opencv/qr_data', '/planner/status', '__name:=det_record'],
                               env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        procs.append(rec)
        js = os.path.join(out, 'summary.json')
        t0 = time.monotonic()
        summ = subprocess.run([sys.executable, package_path('tools', 'mission_summary.py'),
                               '--progress', '0', '--json', js], env=env,
                              timeout=float(gp('~mission_timeout', 650.0)),
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        rospy.loginfo('determinism %s (%d hog processes):%s', name, hogs, summ.stdout)
        try:
            launch.wait(60.0)
        except subprocess.TimeoutExpired:
            pass
        with open(js) as f:
            got = json.load(f)
        got['wall'] = time.monotonic() - t0
    finally:
        for p in reversed(procs):
            stop(p)
        for h in hog:
            h.kill()
            h.wait()
        stop(core)
    got['bag'] = bag
    path = got['result'].get('map_path')
    if path:
        m = load_map(path)
        ag = map_agreement(m.data, m.resolution, m.origin[:2], load_world(default_world_path()))
        got['map'] = {'precision': ag.precision, 'recall': ag.recall}
    return got


def wheel_speeds(bag_path):
    """[(stamp ns, left, right)] of /control/wheel_speeds in a bag."""
    with rosbag.Bag(bag_path) as b:
        return [(m.header.stamp.to_nsec(), m.velocity[0], m.velocity[1])
                for _, m, _ in b.read_messages(topics=['/control/wheel_speeds'])]


def _content(topic, m):
    """What of a message must agree between the runs (stamp first)."""
    st = m.header.stamp.to_nsec()
    if topic == '/control/wheel_speeds':
        return (st, tuple(m.velocity))
    if topic == '/planner/cmd_stamped':
        return (st, m.acc_x, m.acc_y, m.theta_acc, m.stay_still)
    if topic == '/opencv/verdict':
        return (st, tuple(m.symbols))
    if topic == '/slam_gmapping/scan_state':
        return (st, m.x, m.y, m.yaw, m.map_stamp.to_nsec(), m.integrated)
    if topic == '/map':
        return (st, m.info.width, m.info.height, hash(bytes(bytearray(
            (v + 256) % 256 for v in m.data))))
    return (st,)


def first_differences(bag_a, bag_b):
    """{topic: (index, a, b) of the first message that differs, or None; counts}."""
    out = {}
    for topic in COMPARED:
        seqs = []
        for path in (bag_a, bag_b):
            with rosbag.Bag(path) as b:
                seqs.append([_content(topic, m) for _, m, _ in b.read_messages(topics=[topic])])
        first = next(((i, x, y) for i, (x, y) in enumerate(zip(*seqs)) if x != y), None)
        out[topic] = (first, len(seqs[0]), len(seqs[1]))
    return out


class DeterminismTest(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        rospy.init_node('test_determinism')
        gp = rospy.get_param
        folder = gp('~folder', '/tmp/progetto_esame_test_determinism')
        cls.runs = [run_mission('quiet', folder, 0, gp),
                    run_mission('hog', folder, int(gp('~hog_processes', 2)), gp)]
        for name, r in zip(('quiet', 'hog'), cls.runs):
            res = r['result']
            rospy.loginfo('determinism %s: outcome %s, mission %.3f-%.3f s sim in %.1f s wall, '
                          'markers %s, contacts %s, map %s', name, res.get('outcome'),
                          res.get('t_start') or 0, res.get('t_end') or 0, r['wall'],
                          [(m['id'], m['t']) for m in res.get('markers', [])], r['contacts'],
                          r.get('map'))

    def test_same_outcome_rooms_and_contacts(self):
        a, b = (r['result'] for r in self.runs)
        self.assertEqual(a['outcome'], b['outcome'])
        self.assertEqual([v['name'] for v in a['rooms_visited']],
                         [v['name'] for v in b['rooms_visited']])
        self.assertEqual([v.get('result') for v in a['rooms_visited']],
                         [v.get('result') for v in b['rooms_visited']])
        self.assertEqual(self.runs[0]['contacts'], self.runs[1]['contacts'])
        self.assertEqual(a.get('home_reached'), b.get('home_reached'))

    def test_same_markers_at_the_same_times(self):
        a, b = (r['result']['markers'] for r in self.runs)
        self.assertEqual([m['id'] for m in a], [m['id'] for m in b])
        for ma, mb in zip(a, b):
            self.assertLessEqual(abs(ma['t'] - mb['t']), MARKER_DT, (ma, mb))

    def test_same_map_precision(self):
        pa, pb = (r['map']['precision'] for r in self.runs)
        self.assertLessEqual(abs(pa - pb), PRECISION_DELTA, (pa, pb))

    def test_fed_back_outputs_identical(self):
        # stricter than the criteria: every output that feeds back into the
        # simulation is the same message by message, up to where the shorter recording
        # stops (the recorder is stopped at a different point of the shutdown). Three
        # consecutive runs gave identical streams (README, "Same seed, same run")
        diffs = first_differences(*(r['bag'] for r in self.runs))
        for topic, (diff, na, nb) in diffs.items():
            self.assertGreater(min(na, nb), 0, topic)
            self.assertIsNone(diff, '%s differs first at message %s' % (
                topic, diff and '%d: %s vs %s' % (diff[0], str(diff[1])[:200],
                                                  str(diff[2])[:200])))

    def test_wheel_speeds_compared(self):
        a, b = (wheel_speeds(r['bag']) for r in self.runs)
        self.assertGreater(min(len(a), len(b)), 1000)
        first = None
        for x, y in zip(a, b):
            if x != y:
                first = (x, y)
                break
        rospy.loginfo('determinism: wheel speeds %d and %d messages; %s', len(a), len(b),
                      'identical over the common length' if first is None else
                      'first difference at %.3f s: %s vs %s' % (first[0][0] * 1e-9, first[0],
                                                                first[1]))
        for topic, (diff, na, nb) in first_differences(*(r['bag'] for r in self.runs)).items():
            rospy.loginfo('determinism: %s: %d and %d messages; %s', topic, na, nb,
                          'identical over the common length' if diff is None else
                          'first difference at message %d: %s vs %s' % (
                              diff[0], str(diff[1])[:200], str(diff[2])[:200]))


if __name__ == '__main__':
    rostest.rosrun('progetto_esame', 'test_determinism', DeterminismTest)
