#!/usr/bin/env python3
"""Benchmark of the planner's library: cost of one planning step, and scenario outcomes.

Part 1 times the work the planner node does on every 40 Hz scan (obstacle detection,
forces, clearances, a Navigator step) on exact scans of the report's world at random
free poses. Part 2 drives the kinematic robot of test/unit/planner_sim.py (a unicycle
standing in for simulator + control, v 0.066 m/s, omega 0.275 rad/s) through the
planner's scenarios and reports sim time to the goal, escapes, closest approach to a
solid, for several seeds. No ROS needed: /usr/bin/python3 bench/bench_planner.py
"""
import argparse
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'src'))
sys.path.insert(0, os.path.join(HERE, '..', 'test', 'unit'))
from planner_sim import drive, make_scan  # noqa: E402

from progetto_esame.common.world import (
    distance_to_solids,  # noqa: E402
    load_world,  # noqa: E402
)
from progetto_esame.planning.navigator import Navigator, NavParams  # noqa: E402
from progetto_esame.planning.potential_field import (  # noqa: E402
    clearances,
    detect_obstacles,
    total_force,
)

U_TRAP = os.path.join(HERE, '..', 'test', 'rostest', 'u_trap_world.yaml')


def step_costs(n):
    """Mean and max wall time (ms) of each piece of one planning step."""
    world = load_world()
    rng = np.random.default_rng(0)
    poses = []
    while len(poses) < n:
        x, y = rng.uniform(0.3, 13.7), rng.uniform(0.3, 10.7)
        if distance_to_solids(world, x, y) > 0.3:
            poses.append((x, y, rng.uniform(-math.pi, math.pi)))
    scans = [make_scan(world, p, 0.01, rng) for p in poses]
    nav = Navigator(NavParams(), np.random.default_rng(0))
    rows = []
    for name, fn in (
            ('detect_obstacles', lambda p, s: detect_obstacles(s)),
            ('total_force', lambda p, s: total_force(p, (7.0, 7.0), s)),
            ('clearances', lambda p, s: clearances(s)),
            ('Navigator.step', lambda p, s: (nav.set_goal((7.0, 7.0), 0.0), nav.step(1.0, p, s)))):
        times = []
        for p, s in zip(poses, scans):
            t0 = time.perf_counter()
            fn(p, s)
            times.append(time.perf_counter() - t0)
        rows.append((name, 1e3 * np.mean(times), 1e3 * np.max(times)))
    n_obs = [len(detect_obstacles(s)) for s in scans]
    return rows, float(np.mean(n_obs)), int(np.max(n_obs))


SCENARIOS = [
    # name, world, start pose, goal
    ('across the start room', None, (6.2, 0.7, math.pi / 2), (3.3, 1.7)),
    ('behind the start room wall', None, (3.3, 1.7, 2.5), (3.5, 4.3)),
    ('U trap', U_TRAP, (1.5, 3.0, 0.0), (6.5, 3.0)),
    ('start to room 1 (report)', None, (5.5, 1.5, math.pi / 2), (3.0, 8.0)),
    ('room 1 back to start', None, (3.0, 8.0, 0.0), (5.5, 1.5)),
]


def scenarios(seeds, t_max):
    rows = []
    for name, path, start, goal in SCENARIOS:
        world = load_world(path)
        for seed in seeds:
            nav = Navigator(NavParams(), np.random.default_rng(seed), bounds=world.bounds)
            nav.set_goal(goal, 0.0)
            t0 = time.perf_counter()
            robot = drive(world, nav.step, start, t_max,
                          until=lambda: nav.status in ('reached', 'failed'))
            rows.append((name, seed, nav.status, robot.t, nav.escapes, robot.min_clearance,
                         robot.contacts, time.perf_counter() - t0))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--poses', type=int, default=300, help='poses for the step costs')
    ap.add_argument('--seeds', type=int, default=3, help='seeds per scenario')
    ap.add_argument('--t-max', type=float, default=900.0, help='sim s per scenario run')
    a = ap.parse_args()

    rows, mean_obs, max_obs = step_costs(a.poses)
    print('Planning step on exact scans of the report world (%d poses, 360 rays, '
          'noise 0.01 m): %.1f obstacles per scan on average, at most %d'
          % (a.poses, mean_obs, max_obs))
    print('| piece | mean ms | max ms |')
    print('|---|---|---|')
    for name, mean, mx in rows:
        print('| %s | %.3f | %.3f |' % (name, mean, mx))
    print()
    print('Scenarios on the kinematic robot (sim time; the budget at 40 Hz is 25 ms a step)')
    print('| scenario | seed | status | sim s | escapes | closest approach m | contacts | wall s |')
    print('|---|---|---|---|---|---|---|---|')
    for r in scenarios(range(a.seeds), a.t_max):
        print('| %s | %d | %s | %.1f | %d | %.3f | %d | %.1f |' % r)


if __name__ == '__main__':
    main()
