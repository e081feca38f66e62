"""The navigator on the kinematic robot with a map of what the laser saw: the waypoint
follower (lookahead on the global path, the report's field as local controller)."""
import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from planner_sim import KinematicRobot, RayMap  # noqa: E402

from progetto_esame.common.world import load_world  # noqa: E402
from progetto_esame.planning.navigator import Navigator, NavParams  # noqa: E402

WORLDS = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'worlds')


def drive_on_map(world, goal, t_max, params=None, use_map=True):
    nav = Navigator(params or NavParams(), np.random.default_rng(0), bounds=world.bounds)
    robot = KinematicRobot(world, world.start)
    raymap = RayMap(world.bounds)
    nav.set_goal(goal, 0.0)
    etas = []
    while robot.t < t_max and nav.status not in ('reached', 'failed'):
        scan = robot.scan()
        if use_map and int(round(robot.t / robot.dt)) % 40 == 0:
            raymap.integrate(robot.pose, scan)
            nav.set_map(raymap.data(), raymap.resolution, raymap.origin, robot.t)
        robot.apply(nav.step(robot.t, tuple(robot.pose), scan))
        etas.append(nav.eta_0)
    return nav, robot, etas


@pytest.mark.parametrize('name', ['doorway_080', 'doorway_100'])
def test_through_a_narrow_doorway_on_the_path(name):
    world = load_world(os.path.join(WORLDS, name + '.yaml'))
    nav, robot, etas = drive_on_map(world, (6.0, 2.5), 300.0)
    assert nav.status == 'reached', nav.log
    assert robot.contacts == 0
    assert nav.escapes == 0
    # the path is ~6 m: at the report's 0.066 m/s that is ~90 s, with turns ~120 s
    assert robot.t < 200.0
    # in the doorway the range of influence shrank below the report's 1.2 m
    assert min(etas) < 0.7


def test_the_report_field_alone_is_held_by_the_wall():
    """Without the map (the report's planner) the same goal is not reached in that time:
    the straight pull holds the robot against the wall beside the 0.8 m doorway (measured:
    still escaping after 400 s, 3 escapes)."""
    world = load_world(os.path.join(WORLDS, 'doorway_080.yaml'))
    nav, robot, _ = drive_on_map(world, (6.0, 2.5), 200.0, use_map=False)
    assert nav.status != 'reached'
    assert nav.escapes >= 1


def test_the_lookahead_is_the_attractive_goal():
    world = load_world(os.path.join(WORLDS, 'u_trap.yaml'))
    nav, robot, _ = drive_on_map(world, (7.7, 3.0), 5.0)
    assert nav.path is not None and nav.lookahead is not None
    la = nav.lookahead
    d = math.hypot(la[0] - robot.pose[0], la[1] - robot.pose[1])
    assert d <= nav.p.planner.lookahead + 0.15
    assert nav.target == la


def test_u_trap_no_escape_needed_on_the_map():
    world = load_world(os.path.join(WORLDS, 'u_trap.yaml'))
    nav, robot, _ = drive_on_map(world, (7.7, 3.0), 400.0)
    assert nav.status == 'reached', nav.log
    assert robot.contacts == 0


def test_a_path_made_longer_by_the_map_is_not_a_local_minimum():
    """The map reveals a wall across the straight path: the replanned path is longer, and
    the stuck window starts again from it instead of taking the longer way as no progress."""
    from progetto_esame.planning.potential_field import Scan
    res = 0.05
    open_map = np.zeros((100, 160), np.int8)            # 8 x 5 m, all free
    walled = open_map.copy()
    walled[0:80, 78:82] = 100                            # a wall at x = 4 m, open above y = 4 m
    nav = Navigator(NavParams(stuck_window=20.0), np.random.default_rng(0))
    scan = Scan(np.full(360, np.inf), -3.14, 6.28 / 359, 4.0, 0.1, 0.0)
    nav.set_map(open_map, res, (0.0, 0.0), 0.0)
    nav.set_goal((7.0, 1.0), 0.0)
    pose = (1.0, 1.0, 0.0)
    nav.step(0.0, pose, scan)
    assert nav._progress_distance(pose) == pytest.approx(6.0, abs=0.3)
    nav.set_map(walled, res, (0.0, 0.0), 15.0)
    for t in np.arange(15.0, 30.0, 0.5):                 # not moving: 15 s after the replan
        nav.step(float(t), pose, scan)
    assert nav._progress_distance(pose) > 8.0            # around the wall's end
    assert nav.replans == 0 and nav.status == 'moving', nav.log
