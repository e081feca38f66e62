#!/usr/bin/env python3
"""Waits for the planner's mission result and prints it as a readable summary.

Used by ``make run`` next to ``roslaunch progetto_esame mission.launch``: it listens
to the latched ``/planner/result`` (JSON) and to ``/my_robot/collisions``, prints
rooms visited in order, markers found with where the robot was, the outcome, sim
and wall time and the map files, and exits 0 when the mission finished.
"""
import json
import os
import sys
import time

import rospy
from std_msgs.msg import String, UInt32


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


def main():
    rospy.init_node('mission_summary', disable_signals=True)
    start = time.monotonic()
    got = {}
    rospy.Subscriber('/planner/result', String, lambda m: got.update(result=m.data))
    rospy.Subscriber('/my_robot/collisions', UInt32, lambda m: got.update(contacts=m.data))
    while 'result' not in got and not rospy.is_shutdown():
        time.sleep(0.2)
    if 'result' not in got:
        print('mission_summary: no result from the planner', file=sys.stderr)
        return 1
    result = json.loads(got['result'])
    print('\n'.join(summary(result, got.get('contacts'), time.monotonic() - start)), flush=True)
    return 0 if result.get('outcome') in ('found', 'not_found') else 1


if __name__ == '__main__':
    sys.exit(main())
