#!/usr/bin/env python3
"""Waits for the planner's mission result and prints it as a readable summary.

Used by ``make run`` next to ``roslaunch progetto_esame mission.launch``: while the
mission runs it prints a progress line about every ``--progress`` wall seconds (10;
0 = none): sim time, real-time factor over the last interval, the planner's phase,
room and goal (``/planner/status``, ``/x_f`` ``/y_f``), markers decoded so far
(``/opencv/qr_data``) and contacts (``/my_robot/collisions``). At the end it prints
the latched ``/planner/result`` (JSON): rooms visited in order, markers found with
where the robot was, the outcome, sim and wall time and the map files, and exits 0
when the mission finished.
"""
import argparse
import json
import os
import sys
import threading
import time

import rospy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String, UInt32


def progress_line(sim_s, rtf, status, goal, markers, contacts):
    """One line of progress: sim time (s), real-time factor over the last interval,
    the planner's status ("phase room nav"), its goal (x, y) m or None, the marker
    texts decoded so far (in order) and the contact count (None: not known yet)."""
    parts = status.split(' ', 2) if status else []
    if parts:
        room = parts[1] if len(parts) > 1 and parts[1] != '-' else 'the corridor'
        nav = (' (%s)' % parts[2]) if len(parts) > 2 else ''
        where = '%s in %s%s' % (parts[0], room, nav)
    else:
        where = 'waiting for the planner'
    goal_s = 'goal (%.2f, %.2f)' % goal if goal is not None else 'no goal'
    return ('progress: sim %6.1f s (%.2fx real time) | %s, %s | markers %s | '
            'contacts %s' % (sim_s, rtf, where, goal_s,
                             ', '.join(markers) or 'none',
                             '?' if contacts is None else contacts))


def summary(result, contacts, wall_s):
    """The lines of the summary for a result dict."""
    lines = ['', '=== mission summary ===',
             'outcome:        %s (wanted marker %r, %s)' % (
                 result.get('outcome'), result.get('wanted_marker'),
                 'found' if result.get('found') else 'not found'),
             'rooms visited:  %s' % (' -> '.join(
                 '%s [%s]' % (v['name'], v.get('result', '')) for v in result.get('rooms_visited', []))
                 or 'none')]
    for m in result.get('markers', []):
        lines.append('marker %-8s seen at t = %7.1f s with the robot at (%.2f, %.2f) in %s'
                     % (m['id'], m['t'], m['x'], m['y'], m.get('area') or 'the corridor'))
    if not result.get('markers'):
        lines.append('markers:        none seen')
    lines.append('back home:      %s' % ('yes' if result.get('home_reached') else 'no'))
    t0, t1 = result.get('t_start') or 0.0, result.get('sim_time') or 0.0
    lines.append('sim time:       %.1f s   wall time: %.1f s   (%.2fx real time)'
                 % (t1 - t0, wall_s, (t1 - t0) / wall_s if wall_s > 0 else 0.0))
    lines.append('contacts:       %s' % ('unknown' if contacts is None else contacts))
    path = result.get('map_path') or ''
    if path:
        lines.append('map written:    %s + %s' % (path, os.path.splitext(path)[0] + '.pgm'))
    else:
        lines.append('map written:    NONE (see the planner log)')
    return lines


class Progress:
    """What the progress line shows, kept up to date by the subscribers."""

    def __init__(self):
        self.lock = threading.Lock()
        self.sim = 0.0
        self.status = ''
        self.markers = []
        self.contacts = None

    def on_clock(self, m):
        self.sim = m.clock.to_sec()

    def on_status(self, m):
        self.status = m.data

    def on_marker(self, m):
        with self.lock:
            if m.data and m.data not in self.markers:
                self.markers.append(m.data)

    def on_contacts(self, m):
        self.contacts = m.data


def _goal():
    try:
        return float(rospy.get_param('/x_f')), float(rospy.get_param('/y_f'))
    except (KeyError, TypeError, ValueError, rospy.ROSException, OSError):
        return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--progress', type=float, default=10.0,
                    help='wall s between progress lines (0 = none)')
    ap.add_argument('--json', default='',
                    help='also write {result, contacts, wall_s} to this file (tests)')
    args = ap.parse_args(rospy.myargv()[1:])
    rospy.init_node('mission_summary', disable_signals=True)
    start = time.monotonic()
    got = {}
    prog = Progress()
    rospy.Subscriber('/planner/result', String, lambda m: got.update(result=m.data))
    rospy.Subscriber('/my_robot/collisions', UInt32, lambda m: got.update(contacts=m.data))
    if args.progress > 0:
        rospy.Subscriber('/clock', Clock, prog.on_clock, queue_size=1)
        rospy.Subscriber('/planner/status', String, prog.on_status, queue_size=10)
        rospy.Subscriber('/opencv/qr_data', String, prog.on_marker, queue_size=10)
        rospy.Subscriber('/my_robot/collisions', UInt32, prog.on_contacts, queue_size=1)
    last_wall, last_sim = time.monotonic(), 0.0
    while 'result' not in got and not rospy.is_shutdown():
        time.sleep(0.2)
        now = time.monotonic()
        if args.progress > 0 and now - last_wall >= args.progress:
            sim = prog.sim
            with prog.lock:
                markers = list(prog.markers)
            print(progress_line(sim, (sim - last_sim) / (now - last_wall), prog.status,
                                _goal(), markers, prog.contacts), flush=True)
            last_wall, last_sim = now, sim
    if 'result' not in got:
        print('mission_summary: no result from the planner', file=sys.stderr)
        return 1
    result = json.loads(got['result'])
    if args.json:
        with open(args.json, 'w') as f:
            json.dump({'result': result, 'contacts': got.get('contacts'),
                       'wall_s': time.monotonic() - start}, f)
    print('\n'.join(summary(result, got.get('contacts'), time.monotonic() - start)), flush=True)
    return 0 if result.get('outcome') in ('found', 'not_found') else 1


if __name__ == '__main__':
    sys.exit(main())
