"""The mission sequencer: rooms in order, markers, user areas, return home (no ROS)."""
import dataclasses
import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from planner_sim import KinematicRobot, RayMap, run_mission, visible_markers  # noqa: E402

from progetto_esame.common.world import distance_to_solids, load_world, parse_world, rasterize  # noqa: E402
from progetto_esame.planning import mission as mission_mod  # noqa: E402
from progetto_esame.planning.exploration import ExploreParams  # noqa: E402
from progetto_esame.planning.global_planner import CostMap  # noqa: E402
from progetto_esame.planning.mission import Mission, MissionParams, validate_goal  # noqa: E402
from progetto_esame.planning.potential_field import Command  # noqa: E402

WORLD = load_world()


# ------------------------------------------------------------------ goal validation
def true_costmap(world=WORLD, res=0.05):
    """The planning grid of a perfect map of ``world`` (what a finished SLAM map would be);
    cells beyond x = 12 are left unknown."""
    b = world.bounds
    shape = (int(round((b[3] - b[1]) / res)), int(round((b[2] - b[0]) / res)))
    occ = rasterize(world, res, (b[0], b[1]), shape)
    data = np.where(occ, 100, 0).astype(np.int8)
    data[:, int((12.0 - b[0]) / res):] = -1
    return CostMap(data, res, (b[0], b[1]))


@pytest.mark.parametrize('x, y, why', [
    ('abc', 3.0, 'not numbers'), (None, 3.0, 'not numbers'), (True, 3.0, 'not numbers'),
    ([1], 3.0, 'not numbers'), (float('nan'), 3.0, 'not finite'),
    (1.0, float('inf'), 'not finite'), (20.0, 3.0, 'outside the mission bounds'),
    (-1.0, 5.0, 'outside the mission bounds'), (0.0, 5.5, 'occupied'),
    (5.5, 4.3, 'occupied'), (7.0, 3.1, 'closer than the robot radius + margin'),
    (3.0, 5.2, 'closer than the robot radius + margin')])
def test_bad_goals_are_refused_with_the_reason(x, y, why):
    ok, reason = validate_goal(true_costmap(), WORLD.bounds, x, y)
    assert not ok
    assert why in reason


def test_good_goals_are_accepted():
    cm = true_costmap()
    for x, y in ((3.0, 8.0), ('3.5', '8'), (11, 6), (5.5, 1.5)):
        assert validate_goal(cm, WORLD.bounds, x, y) == (True, '')
    # unknown (beyond x = 12 here, a wall included): accepted, planned optimistically
    assert cm.state_at(14.0, 5.0) == 'unknown'
    assert validate_goal(cm, WORLD.bounds, 14.0, 5.0) == (True, '')
    # no map yet: only the bounds and the numbers are checked
    assert validate_goal(None, WORLD.bounds, 5.5, 4.3) == (True, '')


def test_distance_to_solids():
    assert distance_to_solids(WORLD, 5.5, 4.3) == 0.0            # inside the box
    # the start: 1.45 m from the south wall's and the start room east wall's faces
    assert distance_to_solids(WORLD, 5.5, 1.5) == pytest.approx(1.45, abs=1e-6)


# ------------------------------------------------------------------ sequencing, with stubs
class StubNav:
    """Reaches every goal after ``steps`` calls (or fails, for goals listed in ``fail``)."""

    def __init__(self, steps=3, fail=()):
        self.steps, self.fail = steps, list(fail)
        self.goal, self.status, self.log, self.n = None, 'idle', [], 0
        self.goals = []

    target = property(lambda self: self.goal)
    planner = None
    has_map = False

    def set_map(self, *a):
        pass

    def set_goal(self, goal, t=0.0, allow_escape=True):
        self.goal = goal
        self.status = 'idle' if goal is None else 'moving'
        self.n = 0
        if goal is not None:
            self.goals.append(tuple(goal))

    def step(self, t, pose, scan):
        self.n += 1
        if self.n >= self.steps:
            self.status = 'failed' if tuple(self.goal) in self.fail else 'reached'
        return Command(acc_x=1.0)


class StubExplorer:
    """Explores for ``STEPS`` calls and is done."""
    STEPS = 4
    made = []

    def __init__(self, nav, params, rng, bounds, name):
        self.name, self.bounds, self.n, self.cycles, self.events = name, bounds, 0, 0, []
        self.reason = 'stub'
        StubExplorer.made.append(name)

    done = property(lambda self: self.n >= self.STEPS)

    def step(self, t, pose, scan):
        self.n += 1
        self.cycles = self.n
        return Command(theta_acc=1.0)


@pytest.fixture
def stubbed(monkeypatch):
    StubExplorer.made = []
    monkeypatch.setattr(mission_mod, 'Explorer', StubExplorer)

    def make(rooms=('room3', 'room2', 'room1'), wanted='id1', nav=None):
        m = Mission(WORLD, MissionParams(rooms=list(rooms), wanted_marker=wanted))
        m.nav = nav or StubNav()
        return m
    return make


def run_until(m, cond, pose=(5.5, 1.5, 0.0), t0=0.0, n_max=500):
    t = t0
    for _ in range(n_max):
        if cond():
            return t
        m.step(t, pose, None)
        t += 0.025
    raise AssertionError('condition never met; phase %s' % m.phase)


def test_rooms_are_visited_in_order_then_home(stubbed):
    m = stubbed()
    run_until(m, lambda: m.finished)
    assert StubExplorer.made == ['room3', 'room2', 'room1']
    assert m.nav.goals == [(11.0, 6.0), (7.0, 11.0), (3.0, 8.0), (5.5, 1.5)]
    r = m.result()
    assert r['outcome'] == 'not_found' and r['home_reached'] and not r['found']
    assert [v['name'] for v in r['rooms_visited']] == ['room3', 'room2', 'room1']
    assert all(v['result'].startswith('explored') for v in r['rooms_visited'])
    assert m.step(100.0, (5.5, 1.5, 0.0), None) == Command(stay_still=True)


def test_report_order_is_the_default():
    assert MissionParams().rooms == ['room3', 'room2', 'room1']
    assert MissionParams().wanted_marker == 'id1'


def test_destination_follows_the_mission(stubbed):
    m = stubbed()
    m.step(0.0, (5.5, 1.5, 0.0), None)
    assert m.destination == (11.0, 6.0)
    run_until(m, lambda: m.phase == 'return')
    assert m.destination == (5.5, 1.5)


def test_wanted_marker_ends_the_exploration(stubbed):
    m = stubbed()
    run_until(m, lambda: m.phase == 'explore' and m.area.name == 'room2')
    m.on_marker(11.0, 'id1', (7.3, 11.6, 0.0))
    assert m.phase == 'return' and m.found
    run_until(m, lambda: m.finished)
    assert StubExplorer.made == ['room3', 'room2']      # room1 never explored
    r = m.result()
    assert r['outcome'] == 'found'
    assert [(k['id'], k['x'], k['y'], k['area']) for k in r['markers']] == [
        ('id1', 7.3, 11.6, 'room2')]
    assert r['rooms_visited'][-1]['result'] == 'found id1'


def test_another_marker_ends_the_room_and_the_mission_goes_on(stubbed):
    """The report: a marker that is not the wanted one is listed, next room."""
    m = stubbed()
    run_until(m, lambda: m.phase == 'explore' and m.area.name == 'room3')
    m.on_marker(10.0, 'id3', (11.2, 5.0, 0.0))
    assert not m.found and m.phase == 'goto' and m.area.name == 'room2'
    m.on_marker(11.0, 'id3', (7.2, 10.0, 0.0))           # seen again: nothing changes
    assert m.phase == 'goto' and m.area.name == 'room2'
    run_until(m, lambda: m.finished)
    r = m.result()
    assert [v['name'] for v in r['rooms_visited']] == ['room3', 'room2', 'room1']
    assert r['rooms_visited'][0]['result'] == 'found id3 (not the wanted one)'
    assert [k['id'] for k in r['markers']] == ['id3'] and r['outcome'] == 'not_found'


def test_another_marker_seen_inside_the_room_on_the_way_ends_it(stubbed):
    m = stubbed()
    m.step(0.0, (5.5, 1.5, 0.0), None)
    assert m.phase == 'goto' and m.area.name == 'room3'
    m.on_marker(1.0, 'id2', (8.0, 8.0, 0.0))              # from the corridor: room 3 goes on
    assert m.phase == 'goto' and m.area.name == 'room3'
    m.on_marker(2.0, 'id3', (10.5, 5.5, 0.0))             # inside room 3, not there yet
    assert m.phase == 'goto' and m.area.name == 'room2'
    assert m.result()['rooms_visited'][0]['result'] == 'found id3 (not the wanted one)'


def test_home_is_where_the_robot_started(stubbed):
    m = stubbed(rooms=('room2',))
    run_until(m, lambda: m.phase == 'explore', pose=(7.0, 9.8, 1.57))
    m.on_marker(5.0, 'id2', (7.0, 12.0, 0.0))
    assert m.phase == 'return' and m.nav.goals[-1] == (7.0, 9.8)


def test_another_marker_can_be_ignored_until_the_room_is_done(stubbed):
    m = stubbed()
    m.p.next_room_on_marker = False
    run_until(m, lambda: m.phase == 'explore' and m.area.name == 'room3')
    m.on_marker(10.0, 'id3', (11.2, 5.0, 0.0))
    assert m.phase == 'explore' and m.area.name == 'room3'


def test_markers_are_recorded_once(stubbed):
    m = stubbed()
    m.step(0.0, (5.5, 1.5, 0.0), None)
    for t in (1.0, 2.0, 3.0):
        m.on_marker(t, 'id2', (6.0, 2.0, 0.0))
    m.on_marker(4.0, '  ', (6.0, 2.0, 0.0))
    assert len(m.markers) == 1 and m.markers[0]['t'] == 1.0


def test_user_area_is_explored_next_then_the_mission_goes_on(stubbed):
    m = stubbed()
    run_until(m, lambda: m.phase == 'explore' and m.area.name == 'room3')
    ok, why = m.request_area(5.0, 12.5, 9.0)            # inside room 3
    assert ok, why
    assert m.phase == 'goto' and m.area.kind == 'user' and m.destination == (12.5, 9.0)
    assert m.area.bounds == tuple(WORLD.room('room3').bounds)
    run_until(m, lambda: m.finished)
    # the user's area, then room 3 again from the start, then the rest
    assert StubExplorer.made == ['room3', 'user_area_1', 'room3', 'room2', 'room1']
    visits = m.result()['rooms_visited']
    assert visits[0]['result'] == 'interrupted by the user'


def test_second_request_before_arrival_moves_the_user_area(stubbed):
    """/x_f then /y_f, noticed one at a time: one user area, at the final place."""
    m = stubbed(nav=StubNav(steps=50))
    m.step(0.0, (5.5, 1.5, 0.0), None)
    assert m.request_area(1.0, 6.0, 6.0)[0]           # x_f changed first
    assert m.request_area(2.0, 6.0, 2.2)[0]           # then y_f
    assert m.area.name == 'user_area_1' and m.destination == (6.0, 2.2)
    assert m.nav.goals[-1] == (6.0, 2.2)
    assert m.area.bounds == tuple(WORLD.room('start_room').bounds)
    run_until(m, lambda: m.finished)
    names = [v['name'] for v in m.result()['rooms_visited']]
    assert names == ['room3', 'user_area_1', 'room3', 'room2', 'room1']
    assert m.result()['rooms_visited'][1]['y'] == 2.2


def test_bad_user_area_keeps_the_current_goal(stubbed):
    m = stubbed()
    m.step(0.0, (5.5, 1.5, 0.0), None)
    for x, y in (('abc', 1.0), (float('nan'), 2.0), (50.0, 2.0), (5.5, 20.0)):
        ok, why = m.request_area(1.0, x, y)
        assert not ok and why
        assert m.destination == (11.0, 6.0) and m.phase == 'goto'


def test_user_area_while_going_home_then_home_again(stubbed):
    m = stubbed(rooms=['room3'])
    run_until(m, lambda: m.phase == 'return')
    assert m.request_area(1.0, 3.0, 8.0)[0]
    run_until(m, lambda: m.finished)
    assert StubExplorer.made == ['room3', 'user_area_1']
    assert m.nav.goals[-1] == (5.5, 1.5) and m.home_reached
    assert not m.request_area(2.0, 3.0, 8.0)[0]          # finished: nothing more


def test_unknown_room_is_skipped_with_a_message(stubbed):
    m = stubbed(rooms=['room9', 'room1'])
    assert [a.name for a in m.queue] == ['room1']
    assert any("room9" in e for e in m.events)


def test_unreachable_room_is_skipped(stubbed):
    m = stubbed(nav=StubNav(fail=[(11.0, 6.0)]))
    run_until(m, lambda: m.finished)
    assert StubExplorer.made == ['room2', 'room1']
    assert m.result()['rooms_visited'][0]['result'] == 'unreachable'


def test_failed_goal_inside_the_room_explores_from_there(stubbed):
    m = stubbed(rooms=['room3'], nav=StubNav(fail=[(11.0, 6.0)]))
    run_until(m, lambda: m.phase == 'explore', pose=(12.0, 8.0, 0.0))
    assert StubExplorer.made == ['room3']


def test_home_unreachable_gives_up_after_the_attempts(stubbed):
    m = stubbed(rooms=[], nav=StubNav(fail=[(5.5, 1.5)]))
    run_until(m, lambda: m.finished)
    assert m.nav.goals == [(5.5, 1.5)] * MissionParams().home_attempts
    r = m.result()
    assert not r['home_reached'] and r['outcome'] == 'not_found'


def test_interrupted_outcome_is_reported(stubbed):
    m = stubbed()
    m.step(0.0, (5.5, 1.5, 0.0), None)
    assert m.result()['outcome'] == 'unfinished'
    assert m.result('interrupted')['outcome'] == 'interrupted'


# ------------------------------------------------------------------ a real run, kinematic
def small_world():
    """Start room with one room 3 m to the east through a door, a marker inside."""
    return parse_world({
        'bounds': [-0.5, -0.5, 8.5, 4.5], 'start': {'x': 1.5, 'y': 2.0, 'yaw': 0.0},
        'walls': [{'segment': s} for s in (
            [0, 0, 8, 0], [8, 0, 8, 4], [8, 4, 0, 4], [0, 4, 0, 0],
            [3.5, 0, 3.5, 1.4], [3.5, 2.6, 3.5, 4])],
        'rooms': [{'name': 'east', 'reference': [5.0, 2.0], 'bounds': [3.5, 0, 8, 4]}],
        'markers': [{'id': 'id1', 'position': [7.95, 1.0], 'facing': 3.14159}]})


def test_mission_runs_on_the_kinematic_robot():
    world = small_world()
    m = Mission(world, MissionParams(rooms=['east'], wanted_marker='id1'),
                explore_params=ExploreParams(max_cycles=2), rng=np.random.default_rng(0))
    robot = KinematicRobot(world, world.start)
    while robot.t < 600 and not m.finished:
        cmd = m.step(robot.t, tuple(robot.pose), robot.scan())
        for mk in visible_markers(world, robot.pose):
            m.on_marker(robot.t, mk, robot.pose)
        robot.apply(cmd)
    r = m.result()
    assert m.finished and r['home_reached'], m.events
    assert r['outcome'] == 'found'
    assert r['markers'][0]['id'] == 'id1' and r['markers'][0]['area'] == 'east'
    assert math.hypot(robot.pose[0] - 1.5, robot.pose[1] - 2.0) < 0.6
    assert robot.contacts == 0


def test_mission_from_room_3_to_room_2_on_the_map_on_the_kinematic_robot():
    """Pulled straight from inside room 3 at room 2 the field held the robot in room 3's
    north-west corner (four escapes, 730 s, measured before the global planner); on the
    map's path it leaves through the doorway with no local minimum, no door given."""
    m = Mission(WORLD, MissionParams(rooms=['room2'], wanted_marker='id2'),
                rng=np.random.default_rng(0))
    robot = KinematicRobot(WORLD, (11.7, 5.9, 2.0))
    raymap = RayMap(WORLD.bounds)
    while robot.t < 400 and m.phase != 'explore':
        scan = robot.scan()
        if int(round(robot.t / robot.dt)) % 40 == 0:
            raymap.integrate(robot.pose, scan)
            m.set_map(raymap.data(), raymap.resolution, raymap.origin, robot.t)
        robot.apply(m.step(robot.t, tuple(robot.pose), scan))
    assert m.phase == 'explore' and m.area.name == 'room2', m.events
    assert robot.t < 200.0
    assert not any('local minimum' in e for e in m.events), m.events
    assert robot.contacts == 0


def stripped(world):
    """``world`` with every wall, obstacle and door taken out: only what the mission is
    given (bounds, start, rooms' names, reference points and bounds, markers)."""
    rooms = [dataclasses.replace(r, doors=()) for r in world.rooms]
    return dataclasses.replace(world, walls=[], obstacles=[], rooms=rooms)


def test_the_mission_uses_no_wall_obstacle_or_door_of_the_world_file():
    """The same mission given the true world file and one with its walls, obstacles and
    doors stripped drives the same: same events, same path (the robot, the laser and the
    map see the true world in both)."""
    runs = []
    for given in (WORLD, stripped(WORLD)):
        assert given is WORLD or (not given.walls and not given.obstacles)
        m = Mission(given, MissionParams(rooms=['room3', 'room2'], wanted_marker='id2'),
                    rng=np.random.default_rng(3))
        robot, _ = run_mission(WORLD, m, t_max=300.0)
        runs.append((list(m.events), np.array(robot.path)))
    assert runs[0][0] == runs[1][0]
    assert np.array_equal(runs[0][1], runs[1][1])
    assert len(runs[0][1]) > 1000
