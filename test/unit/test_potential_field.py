"""Potential field, obstacle detection, stuck detector and escape of the planner (no ROS)."""
import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from planner_sim import ANGLE_INC, ANGLE_MIN, KinematicRobot, drive, make_scan  # noqa: E402

from progetto_esame.common.world import load_world, parse_world  # noqa: E402
from progetto_esame.planning.navigator import Navigator, NavParams  # noqa: E402
from progetto_esame.planning.potential_field import (  # noqa: E402
    Command,
    FieldParams,
    Obstacle,
    Scan,
    StuckDetector,
    attractive_force,
    choose_escape_goal,
    clearances,
    detect_obstacles,
    obstacle_points,
    repulsive_force,
    total_force,
)

HERE = os.path.dirname(os.path.abspath(__file__))
U_TRAP = os.path.join(HERE, '..', 'rostest', 'u_trap_world.yaml')


def world_of(walls, obstacles=(), bounds=(-10, -10, 10, 10)):
    """A World from wall segments and obstacle dicts (the world file's schema)."""
    return parse_world({'bounds': list(bounds), 'start': {'x': 0.0, 'y': 0.0},
                        'walls': [{'segment': list(w)} for w in walls],
                        'obstacles': list(obstacles)})


def point_to_segments(x, y, segs):
    p, e = segs[:, :2], segs[:, 2:] - segs[:, :2]
    t = np.clip(((x - p[:, 0]) * e[:, 0] + (y - p[:, 1]) * e[:, 1]) / (e ** 2).sum(1), 0, 1)
    return np.hypot(p[:, 0] + t * e[:, 0] - x, p[:, 1] + t * e[:, 1] - y)


# ------------------------------------------------------------------ attractive
def test_attractive_far_is_unit_vector_times_k_a():
    f = attractive_force((1.0, 2.0), (4.0, 6.0), k_a=20.0)
    assert np.allclose(f, 20.0 * np.array([3.0, 4.0]) / 5.0)


def test_attractive_close_is_linear():
    f = attractive_force((1.0, 1.0), (1.3, 0.6), k_a=20.0)
    assert np.allclose(f, 20.0 * np.array([0.3, -0.4]))
    # continuous at the switch |e| = 1: both forms give k_a there
    assert np.allclose(attractive_force((0, 0), (1.0, 0.0)), [20.0, 0.0])
    assert np.allclose(attractive_force((0, 0), (1.0 + 1e-9, 0.0)), [20.0, 0.0])


def test_attractive_zero_at_goal():
    assert np.allclose(attractive_force((2.0, 3.0), (2.0, 3.0)), [0.0, 0.0])


# ------------------------------------------------------------------ detection
def synthetic_scan(ranges):
    return Scan(np.asarray(ranges, float), ANGLE_MIN, ANGLE_INC, 4.0)


def test_no_return_everywhere_means_no_obstacle():
    assert detect_obstacles(synthetic_scan(np.full(360, np.inf))) == []
    assert detect_obstacles(synthetic_scan(np.full(360, 3.0))) == []


def test_nan_and_inf_are_no_return_and_break_runs():
    r = np.full(360, np.inf)
    r[100:110] = 0.8
    r[104] = np.nan           # a missing ray inside: two runs, neither includes it
    r[200:205] = np.nan
    r[300:305] = -np.inf
    obs = detect_obstacles(synthetic_scan(r))
    assert [(o.first, o.last) for o in obs] == [(100, 103), (105, 109)]
    assert all(math.isfinite(o.rho) for o in obs)


def test_one_run_gives_its_minimum_point():
    r = np.full(360, np.inf)
    r[50:60] = [1.1, 1.0, 0.9, 0.8, 0.7, 0.75, 0.85, 0.95, 1.05, 1.15]
    (o,) = detect_obstacles(synthetic_scan(r))
    assert (o.index, o.first, o.last, o.rays) == (54, 50, 59, 10)
    assert o.rho == pytest.approx(0.7)
    assert o.bearing == pytest.approx(ANGLE_MIN + 54 * ANGLE_INC)


def test_rays_at_or_beyond_eta_0_are_not_obstacles():
    r = np.full(360, 1.2)
    r[10] = 1.19
    obs = detect_obstacles(synthetic_scan(r), eta_0=1.2)
    assert [(o.first, o.last) for o in obs] == [(10, 10)]


def test_runs_of_20_rays_stay_whole_and_of_21_are_split():
    for n, parts in ((20, 1), (21, 2)):
        r = np.full(360, np.inf)
        r[100:100 + n] = 0.5 + 0.01 * np.abs(np.arange(n) - n // 2)
        obs = detect_obstacles(synthetic_scan(r), max_run=20)
        assert len(obs) == parts
        assert sum(o.rays for o in obs) == n


def test_wrap_around_obstacle_behind_is_one():
    """A box right behind the laser spans both ends of the sweep: one obstacle."""
    w = world_of([], [{'type': 'box', 'centre': [-0.9, 0.0], 'size': [0.2, 0.2, 0.3]}])
    scan = make_scan(w, (0.0, 0.0, 0.0))
    hit = np.isfinite(scan.ranges) & (scan.ranges < 1.2)
    assert hit[0] and hit[-1] and 2 < hit.sum() <= 20         # it does cross the wrap-around
    obs = detect_obstacles(scan)
    assert len(obs) == 1
    o = obs[0]
    assert o.last < o.first and o.rays == hit.sum()           # the run wraps, all its rays
    # its nearest point is the box face's: 0.9 - 0.1 from the centre, + 0.1 to the laser
    assert o.rho == pytest.approx(0.9, abs=0.01)
    assert abs(abs(o.bearing) - math.pi) < 0.05


def test_wide_wrap_around_obstacle_is_joined_then_split_in_two():
    w = world_of([], [{'type': 'box', 'centre': [-0.8, 0.0], 'size': [0.2, 0.6, 0.3]}])
    scan = make_scan(w, (0.0, 0.0, 0.0))
    hit = np.isfinite(scan.ranges) & (scan.ranges < 1.2)
    assert hit[0] and hit[-1] and hit.sum() > 20
    obs = detect_obstacles(scan)
    assert len(obs) == 2                                       # not three
    assert sum(o.rays for o in obs) == hit.sum()
    pts = obstacle_points(obs, scan, (0.0, 0.0, 0.0))
    assert np.allclose(pts[:, 0], -0.7, atol=0.01)            # both on the box's face


def test_partial_sweep_is_not_joined():
    """Without a full circle the first and last rays are not neighbours."""
    r = np.full(180, np.inf)
    r[:3] = 0.5
    r[-3:] = 0.5
    scan = Scan(r, -math.pi / 2, math.pi / 179, 4.0)
    assert len(detect_obstacles(scan)) == 2


@pytest.mark.parametrize('pose', [(0.6, 0.6, math.radians(225)),     # on the bisector
                                  (0.5, 0.8, math.radians(200)),     # off it
                                  (0.7, 0.45, math.radians(260))])
def test_corner_is_seen_as_two_walls(pose):
    """The report's corner fix: the run covering both walls becomes two obstacles, each
    at its own wall's nearest point, so the robot is pushed off both."""
    w = world_of([(0.0, 0.0, 5.0, 0.0), (0.0, 0.0, 0.0, 5.0)])
    scan = make_scan(w, pose)
    obs = detect_obstacles(scan)
    assert len(obs) == 2
    pts = obstacle_points(obs, scan, pose)
    lx = pose[0] + 0.1 * math.cos(pose[2])
    ly = pose[1] + 0.1 * math.sin(pose[2])
    # one point on each wall (x = 0 and y = 0, walls 0.1 m thick: faces at +-0.05)
    on_wall_x = [abs(p[0] - 0.05) < 0.02 for p in pts]
    on_wall_y = [abs(p[1] - 0.05) < 0.02 for p in pts]
    assert sorted(on_wall_x) == [False, True] and sorted(on_wall_y) == [False, True]
    # and each is that wall's perpendicular foot: the nearest distance to it
    rho = sorted(o.rho for o in obs)
    assert rho == pytest.approx(sorted([lx - 0.05, ly - 0.05]), abs=0.015)


def test_long_straight_wall_split_in_the_middle_keeps_nearest_point():
    w = world_of([(-5.0, 0.0, 5.0, 0.0)])
    pose = (0.0, 0.5, 0.3)
    scan = make_scan(w, pose)
    obs = detect_obstacles(scan)
    assert len(obs) == 2
    laser_y = 0.5 + 0.1 * math.sin(0.3)
    assert min(o.rho for o in obs) == pytest.approx(laser_y - 0.05, abs=0.01)
    pts = obstacle_points(obs, scan, pose)
    assert np.allclose(pts[:, 1], 0.05, atol=0.01)


def test_obstacles_on_world_scans_are_near_true_solids():
    """Every detected point lies on a wall or obstacle face of the report's world."""
    world = load_world()
    segs = world.segments(0.1505)
    rng = np.random.default_rng(3)
    for pose in [(5.5, 1.5, math.pi / 2), (3.0, 8.0, 0.3), (7.5, 5.3, -2.0), (11.0, 6.0, 2.5)]:
        scan = make_scan(world, pose, noise=0.01, rng=rng)
        pts = obstacle_points(detect_obstacles(scan), scan, pose)
        for p in pts:
            assert point_to_segments(p[0], p[1], segs).min() < 0.04


# ------------------------------------------------------------------ repulsive
def test_repulsive_magnitude_and_direction():
    o = Obstacle(index=0, rho=0.5, bearing=math.pi / 2, first=0, last=0, rays=1)
    f = repulsive_force([o], yaw=0.0, k_r=4.0, eta_0=1.2, gamma=2.0)
    mag = 4.0 / 0.25 * (1 / 0.5 - 1 / 1.2)
    assert np.allclose(f, [0.0, -mag])          # obstacle on the left (+y): pushed to -y
    # yaw rotates the bearing into the world frame
    f = repulsive_force([o], yaw=math.pi / 2, k_r=4.0, eta_0=1.2, gamma=2.0)
    assert np.allclose(f, [mag, 0.0], atol=1e-9)


def test_repulsive_is_minus_gradient_of_the_potential():
    """F_r = -grad U_r, U_r = k_r/gamma (1/eta - 1/eta_0)^gamma: checked numerically."""
    k_r, eta_0 = 4.0, 1.2
    for gamma in (2.0, 3.0):
        obstacle = np.array([1.0, 2.0])
        q = np.array([1.3, 2.5])

        def U(p):
            eta = np.hypot(*(p - obstacle))
            return k_r / gamma * (1 / eta - 1 / eta_0) ** gamma

        h = 1e-6
        grad = np.array([(U(q + [h, 0]) - U(q - [h, 0])) / (2 * h),
                         (U(q + [0, h]) - U(q - [0, h])) / (2 * h)])
        d = obstacle - q
        yaw = 0.4
        o = Obstacle(0, float(np.hypot(*d)), math.atan2(d[1], d[0]) - yaw, 0, 0, 1)
        f = repulsive_force([o], yaw, k_r, eta_0, gamma)
        assert np.allclose(f, -grad, rtol=1e-5)


def test_repulsive_zero_beyond_eta_0():
    o = Obstacle(0, 1.25, 0.0, 0, 0, 1)
    assert np.allclose(repulsive_force([o], 0.0, eta_0=1.2), 0.0)


def test_corridor_forces_cancel_sideways():
    w = world_of([(-5.0, -0.6, 5.0, -0.6), (-5.0, 0.6, 5.0, 0.6)])
    pose = (-0.1, 0.0, 0.0)     # laser at the origin, midway between the walls
    f, f_r, obs = total_force(pose, (4.0, 0.0), make_scan(w, pose), FieldParams())
    assert len(obs) >= 2
    assert abs(f_r[1]) < 0.05 * np.abs(f_r).sum() + 1e-6
    assert f[0] > 0


# ------------------------------------------------------------------ stuck, clearances, escape
def test_stuck_detector_needs_progress_over_the_window():
    s = StuckDetector(window=20.0, min_progress=0.2)
    assert not s.update(0.0, 5.0)
    assert not s.update(10.0, 4.9)            # 0.1 m: not enough progress yet
    assert not s.update(19.9, 4.85)
    assert s.update(20.0, 4.85)               # 20 s without 0.2 m of progress
    assert not s.update(21.0, 4.6)            # progress: a new window
    assert not s.update(40.0, 4.6)
    assert s.update(41.0, 4.6)
    assert not s.update(5.0, 4.6)             # time went back (sim restarted): reset


def test_clearances_match_geometry():
    w = world_of([(-1.0, -0.8, 3.0, -0.8), (-1.0, 1.2, 3.0, 1.2), (3.0, -0.8, 3.0, 1.2),
                  (-1.0, -0.8, -1.0, 1.2)])
    c = clearances(make_scan(w, (0.0, 0.0, 0.0)), half_width=0.25)
    assert c['heading'] == pytest.approx(2.95, abs=0.01)
    assert c['left'] == pytest.approx(1.15, abs=0.01)
    assert c['right'] == pytest.approx(0.75, abs=0.01)
    assert c['back'] == pytest.approx(0.95, abs=0.01)
    # rotated robot: directions follow its heading
    c = clearances(make_scan(w, (0.0, 0.0, math.pi / 2)), half_width=0.25)
    assert c['heading'] == pytest.approx(1.15, abs=0.01)
    assert c['right'] == pytest.approx(2.95, abs=0.01)


def test_escape_goal_only_along_free_directions():
    rng = np.random.default_rng(0)
    free = {'heading': 0.6, 'left': 1.0, 'back': 3.3, 'right': 1.0}
    dists = []
    for _ in range(20):
        x, y, name = choose_escape_goal((3.0, 3.0, 0.0), free, rng, goal=(6.0, 3.0),
                                        far_fraction=0.0)
        assert name == 'back'               # the only free one, even though it leads away
        assert y == pytest.approx(3.0)
        dists.append(3.0 - x)
    # uniform between min_distance 1.0 and min(max_distance 2.5, clearance 3.3 - margin 0.5)
    assert 1.0 <= min(dists) < 1.4 and 2.1 < max(dists) <= 2.5 + 1e-9
    # the default: as far as the clearance allows
    x, y, name = choose_escape_goal((3.0, 3.0, 0.0), free, rng, goal=(6.0, 3.0),
                                    max_distance=5.0)
    assert (name, x, y) == ('back', pytest.approx(3.0 - 2.8), pytest.approx(3.0))
    assert choose_escape_goal((0, 0, 0), {'heading': 1.0, 'left': 1.0, 'back': 0.5,
                                          'right': 1.4}, rng) is None


def test_escape_goal_avoids_excluded_and_goal_opposite_directions():
    rng = np.random.default_rng(1)
    free = {'heading': 3.0, 'left': 3.0, 'back': 3.0, 'right': 3.0}
    # robot facing west (away from the goal in the east): heading is 180 deg off the goal
    names = {choose_escape_goal((2.0, 3.0, math.pi), free, rng, goal=(6.0, 3.0),
                                exclude=('back',))[2] for _ in range(50)}
    assert names == {'left', 'right'}
    # the draws are seeded: same seed, same goals
    a = [choose_escape_goal((0, 0, 0), free, np.random.default_rng(7)) for _ in range(3)]
    b = [choose_escape_goal((0, 0, 0), free, np.random.default_rng(7)) for _ in range(3)]
    assert a == b


def test_escape_goal_stays_inside_bounds():
    rng = np.random.default_rng(2)
    free = {'heading': 4.0, 'left': 0.2, 'back': 0.2, 'right': 0.2}
    for _ in range(10):
        x, y, _ = choose_escape_goal((9.5, 0.0, 0.0), free, rng, bounds=(0, -1, 10, 1))
        assert x <= 10.0


# ------------------------------------------------------------------ navigator
def test_navigator_reaches_goal_across_start_room_without_contact():
    world = load_world()
    nav = Navigator(NavParams(), np.random.default_rng(0), bounds=world.bounds)
    nav.set_goal((3.2, 1.6), 0.0)
    robot = drive(world, nav.step, (6.3, 1.0, math.pi / 2), 200.0,
                  until=lambda: nav.status in ('reached', 'failed'))
    assert nav.status == 'reached'
    assert math.hypot(robot.pose[0] - 3.2, robot.pose[1] - 1.6) < NavParams().near_goal_radius
    assert robot.contacts == 0 and robot.min_clearance > 0.3


def test_navigator_turns_on_the_spot_for_a_goal_behind():
    world = world_of([(-5, -5, 5, -5)])
    nav = Navigator()
    nav.set_goal((-1.5, 0.1), 0.0)
    cmd = nav.step(0.0, (0.0, 0.0, 0.0), make_scan(world, (0.0, 0.0, 0.0)))
    assert cmd.theta_acc > 0 and not cmd.stay_still and cmd.acc_x == cmd.acc_y == 0.0
    robot = drive(world, nav.step, (0.0, 0.0, 0.0), 60.0,
                  until=lambda: nav.status == 'reached')
    assert nav.status == 'reached'
    # it turned first (the path stays near the origin for the first ~11 s)
    assert all(math.hypot(p[0], p[1]) < 0.05 for p in robot.path[:400])
    assert robot.contacts == 0


def test_navigator_escapes_the_u_trap():
    """The textbook local minimum: the goal behind the bottom of a U. Without escapes
    the robot stays in the U; with them (seeded) it reaches the goal."""
    world = load_world(U_TRAP)
    stuck = Navigator(NavParams(), np.random.default_rng(0), bounds=world.bounds)
    stuck.set_goal((6.5, 3.0), 0.0, allow_escape=False)
    r = drive(world, stuck.step, (1.5, 3.0, 0.0), 120.0,
              until=lambda: stuck.status in ('reached', 'failed'))
    assert stuck.status == 'failed'
    assert 2.8 < r.pose[0] < 4.0 and 1.9 < r.pose[1] < 4.1        # inside the U

    # with escapes: each random goal is driven to for at most escape_time (60 s)
    nav = Navigator(NavParams(escape_time=60.0), np.random.default_rng(5), bounds=world.bounds)
    nav.set_goal((6.5, 3.0), 0.0)
    robot = KinematicRobot(world, (1.5, 3.0, 0.0))
    spans, current, since = [], None, 0.0
    while robot.t < 600 and nav.status not in ('reached', 'failed'):
        cmd = nav.step(robot.t, tuple(robot.pose), robot.scan())
        if nav.escape_goal != current:
            if current is not None:
                spans.append(robot.t - since)
            current, since = nav.escape_goal, robot.t
        robot.apply(cmd)
    assert nav.status == 'reached'
    assert nav.escapes >= 1 and spans
    assert max(spans) <= 60.0 + 0.1
    assert any('local minimum' in line for line in nav.log)
    assert robot.contacts == 0


def test_navigator_gives_up_an_unreachable_goal():
    world = world_of([(-1, -1, 1, -1), (1, -1, 1, 1), (1, 1, -1, 1), (-1, 1, -1, -1)])
    p = NavParams(stuck_window=5.0, escape_time=10.0, max_escapes=2)
    nav = Navigator(p, np.random.default_rng(0))
    nav.set_goal((4.0, 0.0), 0.0)
    drive(world, nav.step, (0.0, 0.0, 0.0), 300.0,
          until=lambda: nav.status in ('reached', 'failed'))
    assert nav.status == 'failed'
    assert nav.escapes == 2
    cmd = nav.step(400.0, (0.0, 0.0, 0.0), make_scan(world, (0.0, 0.0, 0.0)))
    assert cmd == Command(stay_still=True)


def test_navigator_without_goal_stays_still():
    nav = Navigator()
    cmd = nav.step(0.0, (0, 0, 0), synthetic_scan(np.full(360, np.inf)))
    assert cmd.stay_still
