"""The exploration routine: spins, 1 m steps, turns at obstacles, stopping rule (no ROS)."""
import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from planner_sim import KinematicRobot, make_scan  # noqa: E402

from progetto_esame.common.world import parse_world  # noqa: E402
from progetto_esame.planning.exploration import ExploreParams, Explorer, Spin  # noqa: E402
from progetto_esame.planning.navigator import Navigator, NavParams  # noqa: E402


def box_world(xmin, ymin, xmax, ymax, extra=()):
    walls = [(xmin, ymin, xmax, ymin), (xmax, ymin, xmax, ymax), (xmax, ymax, xmin, ymax),
             (xmin, ymax, xmin, ymin)] + list(extra)
    return parse_world({'bounds': [xmin - 1, ymin - 1, xmax + 1, ymax + 1],
                        'start': {'x': (xmin + xmax) / 2, 'y': (ymin + ymax) / 2},
                        'walls': [{'segment': list(w)} for w in walls]})


def run(explorer, robot, t_max):
    """Steps explorer + kinematic robot; returns the list of (t, state, pose)."""
    trace = []
    while robot.t < t_max and not explorer.done:
        cmd = explorer.step(robot.t, tuple(robot.pose), robot.scan())
        trace.append((robot.t, explorer.state, tuple(robot.pose), cmd))
        robot.apply(cmd)
    return trace


def test_spin_measures_a_full_turn_across_the_wrap():
    s = Spin(2 * math.pi, 1.0, 0.03, 60.0)
    yaw, t = 3.0, 0.0
    while not s.done:
        cmd = s.step(t, (yaw + math.pi) % (2 * math.pi) - math.pi)
        if s.done:
            break
        assert cmd.theta_acc == 1.0
        yaw += 0.275 * 0.025
        t += 0.025
    assert s.turned == pytest.approx(2 * math.pi, abs=0.04)
    assert not s.timed_out
    assert 2 * math.pi / 0.275 - 0.1 < t < 2 * math.pi / 0.275 + 0.1


def test_spin_clockwise_and_timeout():
    s = Spin(-math.pi / 2, 1.0, 0.03, 5.0)
    assert s.step(0.0, 0.0).theta_acc == -1.0
    cmd = s.step(6.0, 0.0)                     # the robot never turned
    assert s.done and s.timed_out and cmd.stay_still


def test_routine_spins_first_then_steps_one_metre_and_spins_again():
    world = box_world(0, 0, 12, 12)
    robot = KinematicRobot(world, (2.0, 6.0, 0.0))
    ex = Explorer(Navigator(NavParams()), ExploreParams(max_cycles=3), np.random.default_rng(0))
    trace = run(ex, robot, 400.0)
    assert ex.done and ex.reason == '3 cycles done' and ex.cycles == 3
    # the first state is the initial spin, done on the spot
    spin = [p for t, s, p, c in trace if s == 'spin']
    assert spin and max(math.hypot(p[0] - 2.0, p[1] - 6.0) for p in spin) < 0.01
    assert any(c.theta_acc > 0 for t, s, p, c in trace if s == 'spin')
    # positions where the spins of the main cycle happened: 1 m apart along +x
    stops = []
    for t, s, p, c in trace:
        if s == 'spin_cycle' and (not stops or stops[-1][0] != round(p[0], 1)):
            stops.append((round(p[0], 1), p))
    xs = [p[0] for _, p in stops]
    assert len(xs) == 3
    assert np.allclose(np.diff([2.0] + xs), 1.0, atol=0.2)
    assert robot.contacts == 0


def test_obstacle_ahead_closer_than_2_2_m_makes_it_turn():
    world = box_world(0, 0, 12, 12)
    # facing +x, the east wall 2.0 m ahead of the robot's centre
    robot = KinematicRobot(world, (9.95, 6.0, 0.0))
    ex = Explorer(Navigator(NavParams()), ExploreParams(max_cycles=1), np.random.default_rng(0))
    trace = run(ex, robot, 200.0)
    turns = [c.theta_acc for t, s, p, c in trace if s == 'turn' and c.theta_acc]
    assert turns, 'no turn'
    assert any('turning' in e for e in ex.events)
    # after the turn of 90 deg the step went along +y or -y, not towards the wall
    last = trace[-1][2]
    assert abs(last[0] - 9.95) < 0.2 and abs(last[1] - 6.0) > 0.7


@pytest.mark.parametrize('seed', range(6))
def test_blocked_side_makes_it_take_the_other(seed):
    """Wall ahead and on the left: whatever the random draw, it turns right."""
    world = box_world(0, 0, 12, 12)
    pose = (10.0, 10.5, 0.0)      # east wall 1.95 m ahead, north wall 1.45 m on the left
    ex = Explorer(Navigator(), ExploreParams(), np.random.default_rng(seed))
    ex.t_start = 0.0
    blocked = ex.blocked(pose, make_scan(world, pose))
    assert blocked['heading'] and blocked['left'] and not blocked['right']
    ex.state = 'check'
    ex.step(1.0, pose, make_scan(world, pose))
    assert ex.state == 'turn' and ex._spin.angle == pytest.approx(-math.pi / 2)


def test_both_sides_blocked_turns_180():
    world = box_world(0, 0, 12, 2.5)        # a 2.5 m wide corridor, facing its end
    pose = (10.5, 1.25, 0.0)
    ex = Explorer(Navigator(), ExploreParams(), np.random.default_rng(0))
    ex.t_start = 0.0
    ex.state = 'check'
    ex.step(1.0, pose, make_scan(world, pose))
    assert ex.state == 'turn' and ex._spin.angle == pytest.approx(math.pi)
    assert 'turning back' in ex.events[-1]


def test_left_right_choice_is_random_but_seeded():
    world = box_world(0, 0, 12, 12)
    pose = (10.0, 6.0, 0.0)                # wall ahead only: both sides free

    def turn_angles():
        angles = []
        for seed in range(12):
            ex = Explorer(Navigator(), ExploreParams(), np.random.default_rng(seed))
            ex.t_start, ex.state = 0.0, 'check'
            ex.step(1.0, pose, make_scan(world, pose))
            angles.append(ex._spin.angle)
        return angles
    angles = turn_angles()
    assert set(np.round(angles, 3)) == {round(math.pi / 2, 3), round(-math.pi / 2, 3)}
    assert turn_angles() == angles


def test_room_bounds_count_as_blocked():
    world = box_world(0, 0, 12, 12)
    pose = (3.0, 3.0, 0.0)                 # open space ahead, but the room ends at x = 3.5
    ex = Explorer(Navigator(), ExploreParams(room_margin=0.4), np.random.default_rng(0),
                  bounds=(0.0, 0.0, 3.5, 12.0))
    b = ex.blocked(pose, make_scan(world, pose))
    assert b['heading'] and not b['left'] and b['back'] is False
    ex_free = Explorer(Navigator(), ExploreParams(), np.random.default_rng(0))
    assert not ex_free.blocked(pose, make_scan(world, pose))['heading']


def test_boxed_in_robot_ends_the_routine():
    world = box_world(0, 0, 2.0, 2.0)
    robot = KinematicRobot(world, (1.0, 1.0, 0.3))
    ex = Explorer(Navigator(), ExploreParams(max_turns=3), np.random.default_rng(0))
    run(ex, robot, 400.0)
    assert ex.done and ex.reason == 'boxed in' and ex.cycles == 0
    assert robot.contacts == 0


def test_time_budget_ends_the_routine():
    world = box_world(0, 0, 12, 12)
    robot = KinematicRobot(world, (2.0, 6.0, 0.0))
    ex = Explorer(Navigator(), ExploreParams(time_budget=30.0), np.random.default_rng(0))
    trace = run(ex, robot, 100.0)
    assert ex.done and ex.reason.startswith('time budget')
    assert trace[-1][0] == pytest.approx(30.0, abs=0.1)


def test_a_step_back_to_where_it_looked_around_ends_the_routine():
    """Between two walls 4.5 m apart (both sides 1 m away) the routine turns back at each
    end: from x = 2.5 (wall 2.0 m ahead) it steps to x = 1.5 (wall 1.5 m behind), turns
    back and steps to x = 2.5 again, where it has spun already: it ends there instead of
    repeating the same two looks until max_cycles (hidden_marker's store, real run)."""
    world = box_world(0, 0, 4.5, 2.0)
    robot = KinematicRobot(world, (2.5, 1.0, 0.0))
    ex = Explorer(Navigator(), ExploreParams(), np.random.default_rng(0))
    trace = run(ex, robot, 600.0)
    assert ex.done and ex.reason.startswith('back at (2.5') and ex.cycles == 2
    assert [e.endswith('turning back') for e in ex.events if 'turning' in e] == [True, True]
    assert len(ex.spun_at) == 2 and abs(ex.spun_at[1][0] - 1.5) < 0.25
    assert robot.contacts == 0
    t_revisit = trace[-1][0]
    # without the rule the same routine goes on to its 6 cycles between the same two points
    robot = KinematicRobot(world, (2.5, 1.0, 0.0))
    ex = Explorer(Navigator(), ExploreParams(revisit_radius=0.0), np.random.default_rng(0))
    trace = run(ex, robot, 600.0)
    assert ex.done and ex.reason == '6 cycles done'
    assert trace[-1][0] > t_revisit + 150.0
