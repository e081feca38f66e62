"""The offline loop closure (slam/posegraph.py): solver, matcher, and a drifting drive."""
import dataclasses
import math

import numpy as np
import pytest

from progetto_esame.common.geometry import wrap_angle
from progetto_esame.common.world import load_world
from progetto_esame.slam import LaserGeometry, compose, relative, synthetic
from progetto_esame.slam.posegraph import (
    LoopClosureParams,
    PoseGraph,
    _branch_and_bound,
    _errors,
    _Field,
    _filter_xy_shapes,
    _search,
    _voxel,
    calibrate_odometry,
    calibration_by_loops,
    close_loops,
    filter_heading_stds,
    fuse_poses,
    heading_calibration_from_loops,
    heading_noise_from_loops,
    in_view,
    loop_heading_loglik,
    loop_mahalanobis,
    match_correlative,
    odometry_noise,
    odometry_scale_by_likelihood,
    odometry_scale_from_loops,
    optimize_pose_graph,
    pair_covariance,
    recalibrate_heading,
    scan_normal_information,
    scan_points,
    score_in_view,
    search_windows,
    solve_robust,
)


def test_edge_jacobians_are_the_derivatives_of_the_error():
    rng = np.random.default_rng(3)
    x = rng.normal(0.0, 2.0, (2, 3))
    z = rng.normal(0.0, 1.0, (1, 3))
    i, j = np.array([0]), np.array([1])
    _, A, B = _errors(x, i, j, z)
    h = 1e-6
    for node, J in ((0, A[0]), (1, B[0])):
        for k in range(3):
            xp, xm = x.copy(), x.copy()
            xp[node, k] += h
            xm[node, k] -= h
            num = (_errors(xp, i, j, z)[0][0] - _errors(xm, i, j, z)[0][0]) / (2 * h)
            np.testing.assert_allclose(J[:, k], num, atol=1e-6)


def _square(n_side=10, side=4.0):
    """True poses around a square, first pose again at the end."""
    poses, p = [], np.zeros(3)
    for _ in range(4):
        for _ in range(n_side):
            poses.append(p.copy())
            p = compose(p, [side / n_side, 0.0, 0.0])
        p = compose(p, [0.0, 0.0, math.pi / 2])
    poses.append(p.copy())
    return np.array(poses)


def test_one_exact_loop_edge_pulls_a_drifted_square_back():
    truth = _square()
    rng = np.random.default_rng(0)
    u = [relative(truth[t], truth[t + 1]) for t in range(len(truth) - 1)]
    odo = [truth[0]]
    for d in u:                              # 2 deg of heading error per edge
        odo.append(compose(odo[-1], d + [0.0, 0.0, math.radians(2.0)] + rng.normal(0, 1e-3, 3)))
    odo = np.array(odo)
    g = PoseGraph(odo)
    for t, d in enumerate(u):
        g.add(t, t + 1, relative(odo[t], odo[t + 1]), np.diag([1e4, 1e4, 1e3]), False)
    g.add(0, len(truth) - 1, relative(truth[0], truth[-1]), np.diag([1e6] * 3), True)
    x = optimize_pose_graph(odo, *g.arrays())
    before = np.hypot(*(odo[-1, :2] - truth[-1, :2]))
    after = np.hypot(*(x[-1, :2] - truth[-1, :2]))
    # measured, rng seeds 0-4: before 3.11-3.15 m, after < 1e-5 m
    assert before > 2.0                      # 80 deg of drift: the square does not close
    assert after < 0.01
    np.testing.assert_allclose(x[0], odo[0], atol=1e-9)   # node 0 is fixed


def test_an_inconsistent_loop_edge_is_removed_and_the_good_ones_kept():
    truth = _square()
    g = PoseGraph(truth.copy())
    for t in range(len(truth) - 1):
        g.add(t, t + 1, relative(truth[t], truth[t + 1]), np.diag([1e4, 1e4, 1e3]), False)
    n = len(truth) - 1
    for a, b in ((0, n), (1, n - 1), (5, 25)):
        g.add(a, b, relative(truth[a], truth[b]), np.diag([400.0, 400.0, 1e4]), True)
    g.add(10, 30, relative(truth[10], truth[30]) + [1.5, 0.0, 0.3],
          np.diag([400.0, 400.0, 1e4]), True)                        # a false match
    (x, keep), dropped = solve_robust(g, truth, 16.3)
    assert dropped == 1 and not keep[-1] and keep[-4:-1].all()
    assert np.abs(x[:, :2] - truth[:, :2]).max() < 1e-3


def _box_points(rng, n=400):
    """End points of a 6 x 4 m room with a pillar, in the room's frame (1 cm noise)."""
    t = rng.uniform(0, 1, n)
    side = rng.integers(0, 5, n)
    xy = np.where(side[:, None] == 0, np.stack([6 * t, 0 * t], 1),
         np.where(side[:, None] == 1, np.stack([6 + 0 * t, 4 * t], 1),
         np.where(side[:, None] == 2, np.stack([6 * t, 4 + 0 * t], 1),
         np.where(side[:, None] == 3, np.stack([0 * t, 4 * t], 1),
                  np.stack([2 + 0.5 * np.cos(6.3 * t), 1.5 + 0.5 * np.sin(6.3 * t)], 1)))))
    return xy - [3.0, 2.0] + rng.normal(0.0, 0.01, xy.shape)


def _in_frame(points, pose):
    """The points (world frame) as seen from ``pose``."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    d = points - pose[:2]
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], 1)


def test_the_correlative_match_finds_the_pose_from_a_wrong_guess():
    rng = np.random.default_rng(1)
    target = _box_points(rng)
    true = np.array([0.4, -0.3, math.radians(7.0)])
    query = _in_frame(_box_points(rng), true)
    lp = LoopClosureParams()
    pose, score, ambiguous, _ = match_correlative(query, target, [0.0, 0.2, 0.0], lp)
    assert np.hypot(*(pose[:2] - true[:2])) < 0.03
    assert abs(pose[2] - true[2]) < math.radians(0.5)
    # seeds 1-5 of the points: 0 mm and 0-0.4 deg off, score 0.83-0.87 (measured)
    assert score > 0.75 and not ambiguous


@pytest.mark.parametrize('seed', range(6))
def test_the_branch_and_bound_finds_the_brute_force_optimum(seed):
    # boxes (a peak), corridors (a ridge) and clutter (many peaks), guesses up to 1.5 m off
    rng = np.random.default_rng(seed)
    kind = seed % 3
    if kind == 0:
        target = _box_points(rng)
    elif kind == 1:
        x = rng.uniform(-6, 6, 300)
        target = np.stack([x, np.where(rng.uniform(size=300) < 0.5, -1.0, 1.0)], 1)
    else:
        target = rng.uniform(-4, 4, (250, 2))
    true = np.array([*rng.uniform(-1.5, 1.5, 2), rng.uniform(-0.15, 0.15)])
    query = _in_frame(target[rng.permutation(len(target))[:200]], true)
    lp = LoopClosureParams()
    fld = _Field(target, lp.resolution, lp.sigma, lp.search_xy + 1.0)
    q = _voxel(query, lp.voxel)
    g = np.arange(-40, 41, 2)
    thetas = np.radians(np.arange(-12, 13))
    guess = np.zeros(3)
    th, off = _branch_and_bound(fld, q, guess, thetas, g, 42)
    offsets = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    brute = _search(fld, fld.coarse, q, guess, thetas, offsets, 42)
    found = _search(fld, fld.coarse, q, guess, np.array([th]), off[None, :], 42)[0, 0]
    assert found == pytest.approx(brute.max(), abs=1e-12)


def test_a_field_cut_to_a_region_keeps_the_values_of_the_whole_field():
    # a long-range target (40 m across) cut to a 6 m box
    rng = np.random.default_rng(4)
    target = rng.uniform(-20.0, 20.0, (2000, 2))
    whole = _Field(target, 0.05, 0.07, 4.76)
    cut = _Field(target, 0.05, 0.07, 4.76, (np.array([-1.3, 2.1]), np.array([4.7, 8.1])))
    assert cut.value.size < 0.05 * whole.value.size
    off = np.round((cut.origin - whole.origin) / 0.05).astype(int)
    np.testing.assert_allclose(cut.origin, whole.origin + off * 0.05, atol=1e-9)
    # the region's cells (and 8 sigma of margin beyond it) in both grids
    y0, x0 = np.floor((np.array([2.1, -1.3]) - cut.origin[::-1]) / 0.05).astype(int)
    y1, x1 = np.floor((np.array([8.1, 4.7]) - cut.origin[::-1]) / 0.05).astype(int)
    assert y0 >= 11 and x0 >= 11 and y1 < cut.value.shape[0] - 11 and x1 < cut.value.shape[1] - 11
    np.testing.assert_allclose(cut.value[y0:y1, x0:x1],
                               whole.value[off[1] + y0:off[1] + y1, off[0] + x0:off[0] + x1],
                               atol=1e-12)


def test_the_peak_is_interpolated_between_the_search_steps():
    # poses off the search's 5 cm / 0.2 deg grid, point seeds 1-20
    errors = {False: [], True: []}
    for seed in range(1, 21):
        rng = np.random.default_rng(seed)
        target = _box_points(rng)
        true = np.array([0.4 + rng.uniform(-0.05, 0.05), -0.3 + rng.uniform(-0.05, 0.05),
                         math.radians(7.0 + rng.uniform(-1.0, 1.0))])
        query = _in_frame(_box_points(rng), true)
        for subcell in errors:
            pose, _, _, _ = match_correlative(query, target, [0.0, 0.2, 0.0],
                                              LoopClosureParams(subcell=subcell))
            errors[subcell].append(np.hypot(*(pose[:2] - true[:2])))
    # measured: median 21 mm (max 35) on the grid's steps, 7.9 mm (max 19) interpolated
    assert np.median(errors[True]) < 0.012
    assert np.median(errors[True]) < 0.6 * np.median(errors[False])


def test_a_corridor_is_ambiguous():
    rng = np.random.default_rng(2)
    x = rng.uniform(-6, 6, 300)
    target = np.stack([x, np.where(rng.uniform(size=300) < 0.5, -1.0, 1.0)], 1)
    x = rng.uniform(-3, 3, 200)
    query = np.stack([x, np.where(rng.uniform(size=200) < 0.5, -1.0, 1.0)], 1)
    pose, score, ambiguous, _ = match_correlative(query, target, [0.3, 0.0, 0.0],
                                                  LoopClosureParams())
    # rng seeds 2-6: score 0.82-0.87, ambiguous every time
    assert score > 0.8 and ambiguous


def _corridor_loop(scale, drift):
    """A loop around the default world's corridor, twice along its first leg: the true
    poses, the odometry's (``scale``, ``drift`` rad/m) and the end points, one scan
    per 0.4 m or 0.4 rad."""
    world = load_world()
    route = [(6.0, 3.6), (9.0, 4.0), (9.0, 10.0), (5.0, 10.0), (5.0, 4.0), (9.0, 4.0),
             (9.0, 8.0)]
    geo = LaserGeometry.from_pose(synthetic.LASER_ANGLES, synthetic.LASER_X)
    truth, odom, points, last = [], [], [], None
    for _, tr, od, r in synthetic.drive(world, route, scale=scale, drift=drift, dt=0.2, seed=1):
        if last is None or np.hypot(*(od[:2] - last[:2])) > 0.4 or abs(od[2] - last[2]) > 0.4:
            truth.append(tr)
            odom.append(od)
            points.append(scan_points(r, geo, synthetic.RANGE_MIN, synthetic.RANGE_MAX, 4.0))
            last = od
    return np.array(truth), np.array(odom), points


def _ate(est, truth):
    """Position RMS (m) after the best rigid alignment of ``est`` to ``truth``."""
    a, b = est[:, :2] - est[:, :2].mean(0), truth[:, :2] - truth[:, :2].mean(0)
    u, _, vt = np.linalg.svd(a.T @ b)
    return float(np.sqrt(((((u @ vt).T @ a.T).T - b) ** 2).sum(1).mean()))


@pytest.mark.parametrize('drift', [0.005, 0.01, 0.015, 0.03])
def test_loop_closure_cuts_the_error_of_a_drifting_loop(drift):
    # a loop around the default world's corridor, twice along its first leg, with
    # the odometry's poses as the trajectory (`drift` rad/m of heading drift, 3 % scale)
    truth, odom, points = _corridor_loop((0.03, 0.01), drift)
    x, stats = close_loops(odom, points, LoopClosureParams())
    ate = lambda est: _ate(est, truth)
    # measured (laser seeds 1-3, the drift is deterministic): drift 0.005, 0.01 and
    # 0.015 rad/m: odometry 0.22, 0.35 and 0.49 m, after 0.056-0.079 m, 17-23 loop edges
    # of 21-29 tried (the edges matched again on the solution, the default since
    # session 19, laser seed 1: 0.054, 0.053, 0.065 m, against 0.056, 0.057, 0.077).
    # At 0.015 only the matches judged on what both scans could see pass
    # (min_view_score; on all the query's points none did, 0 of 13): the first
    # closures within the search window (search_theta 0.21 rad) bring the rest in. At
    # 0.03 rad/m (0.88 m) every closure is >12 deg off, outside the window: no edge
    # may pass then (seeds 1-5: 0 of 14), nothing moves
    assert ate(odom) > 0.2
    if drift < 0.03:
        assert ate(x) < 0.5 * ate(odom)
        assert stats['loops'] >= 8 and stats['removed'] == 0
    else:
        assert stats['loops'] == 0
        assert np.allclose(x, odom, atol=1e-6)


def _noisy_odometry(truth, a, c, d, rng):
    """Odometry integrated from the true increments, each with a translation error of
    std a per m and a rotation error of c per m plus d per rad."""
    od = [truth[0]]
    for p, q in zip(truth[:-1], truth[1:]):
        u = relative(p, q)
        dist, rot = np.hypot(u[0], u[1]), abs(u[2])
        u = u + rng.normal(0.0, 1.0, 3) * [a * dist, a * dist, c * dist + d * rot]
        od.append(compose(od[-1], u))
    return np.array(od)


@pytest.mark.parametrize('a, c, d', [(0.02, 0.002, 0.02), (0.05, 0.005, 0.05),
                                     (0.03, 0.001, 0.01)])
def test_odometry_noise_is_measured_against_the_filter_and_ignores_its_jumps(a, c, d):
    rng = np.random.default_rng(3)
    # a wandering path, 0.3-0.5 m and up to 0.5 rad between scans
    truth = [np.zeros(3)]
    for _ in range(600):
        truth.append(compose(truth[-1], [rng.uniform(0.3, 0.5), 0.0, rng.uniform(-0.5, 0.5)]))
    truth = np.array(truth)
    odom = _noisy_odometry(truth, a, c, d, rng)
    # the filter: 2 cm and 0.3 deg of error per pose, and two relocalisation jumps
    # (the rest of its trajectory moved rigidly)
    poses = truth + rng.normal(0.0, 1.0, truth.shape) * [0.02, 0.02, 0.005]
    poses[200:260, :2] += 0.8
    poses[400:] = [compose([1.0, -2.0, 0.3], p) for p in poses[400:]]
    est = odometry_noise(poses, odom)
    # what weighs an edge: the std per scan on this path, estimated over true
    u = np.array([relative(p, q) for p, q in zip(truth[:-1], truth[1:])])
    dist, rot = np.hypot(u[:, 0], u[:, 1]), np.abs(u[:, 2])
    xy = np.sqrt(((est[0] * dist) ** 2 + (est[1] * rot) ** 2).mean() / ((a * dist) ** 2).mean())
    th = np.sqrt(((est[2] * dist) ** 2 + (est[3] * rot) ** 2).mean()
                 / ((c * dist) ** 2 + (d * rot) ** 2).mean())
    # measured over rng seeds 0-4 and these three cases: xy 0.65-1.16, theta 0.95-1.82
    # (theta high: the filter's own heading error is partly taken for the odometry's;
    # the split between the per-m and per-rad terms is not identifiable, their sum is)
    assert 0.6 < xy < 1.3
    assert 0.9 < th < 1.9


@pytest.mark.parametrize('particle_free_space, layout, from_loops, calibration, noise',
                         [(False, 'estimate', False, 'filter', 'scale'),
                          (True, 'estimate', False, 'filter', 'scale'),
                          (False, 'fused', False, 'filter', 'scale'),
                          (False, 'estimate', True, 'filter', 'scale'),
                          (False, 'estimate', True, 'loops', 'scale'),
                          (False, 'estimate', True, 'solution', 'scale'),
                          (False, 'estimate', True, 'filter', 'ml'),
                          (False, 'estimate', True, 'loops', 'ml'),
                          (False, 'estimate', True, 'filter', 'walk'),
                          (False, 'estimate', True, 'loops', 'walk')])
def test_the_replay_closes_the_filters_loop_with_the_odometry_beside_it(particle_free_space,
                                                                       layout, from_loops,
                                                                       calibration, noise):
    # slam_gmapping_replay --close_loops on the filter's own output: a loop of the
    # default world's corridor with drifting odometry, the report's filter (20
    # particles); the corrected trajectory keeps its stamps, the map is drawn at it.
    # particle_free_space (config/gmapping.yaml's clear_no_return) kept no scans to
    # draw from, and the replay failed on an index
    from progetto_esame.nodes.slam_gmapping_replay import close_trajectory_loops
    from progetto_esame.slam import GMappingParams, GridSlamProcessor
    world = load_world()
    slam = GridSlamProcessor(GMappingParams(particles=20, srr=0.01, srt=0.02, str=0.01,
                                            stt=0.02, linearUpdate=0.4, angularUpdate=0.4,
                                            particle_free_space=particle_free_space),
                             seed=1)
    slam.configure_laser(LaserGeometry.from_pose(synthetic.LASER_ANGLES, synthetic.LASER_X),
                         synthetic.RANGE_MIN, synthetic.RANGE_MAX)
    route = [(6.0, 3.6), (9.0, 4.0), (9.0, 10.0), (5.0, 10.0), (5.0, 4.0), (9.0, 4.0)]
    truth, odometry = {}, []
    for t, tr, od, r in synthetic.drive(world, route, scale=(0.03, 0.01), drift=0.01,
                                        dt=0.2, seed=1):
        if slam.process_scan(r, od, t):
            truth[round(t, 3)] = tr
            odometry.append(od)
    traj = slam.trajectory()
    out, grid, st = close_trajectory_loops(slam, traj, np.array(odometry),
                                           LoopClosureParams(layout=layout,
                                                             odometry_from_loops=from_loops,
                                                             odometry_calibration=calibration,
                                                             loop_noise=noise))
    assert out.shape == traj.shape and np.array_equal(out[:, 0], traj[:, 0])
    assert grid.data.size > 0
    assert st['loops'] >= 3 and len(st['odometry_sigma']) == 4

    def ate(est):
        ref = np.array([truth[round(s, 3)] for s in est[:, 0]])
        return _ate(est[:, 1:], ref)
    # the odometry's bias (3 % long, 1 % over-turning, 0.01 rad/m of drift) found
    # from the filter's trajectory: measured over filter seeds 1-4, scale 0.970-0.973,
    # gain 0.988-0.990, drift -0.0084..-0.0095 rad/m
    scale, gain, drift = st['odometry_calibration']
    assert scale == pytest.approx(1 / 1.03, abs=0.005)
    assert gain == pytest.approx(1 / 1.01, abs=0.005)
    assert drift == pytest.approx(-0.01, abs=0.0025)
    # the position RMS after the rigid alignment slam_score.py's ATE uses (loop edges
    # cannot undo the trajectory's rotation about its first pose, which dominated the
    # unaligned figure this test used before session 19: docs/slam.md, session 18).
    # Measured over filter seeds 1-4 and these eight cases, the edges matched again on
    # the solution's and the odometry's layouts (the default): the filter's own
    # 0.022-0.037 m, after 0.004-0.011, ratio 0.15-0.46 (the solution's layout only:
    # 0.15-0.50; each edge as first matched, rematch off: 0.15-0.47). The estimate's
    # layout without the loops' re-weighing 0.005-0.006 (0.17-0.28); the fused layout
    # 0.004-0.007 (0.15-0.30; the simulator's filter is precise: its jitter measured
    # 6-8 mm and 0.12-0.25 deg); the odometry re-weighed by the loop edges
    # 0.0065-0.0075 (0.21-0.34), its heading error scaled by 0.001-0.45; its turn gain
    # and drift corrected by the loops 0.0065-0.0087 (0.26-0.34); fitted again to the
    # solution 0.006-0.010 (0.20-0.46); the heading noise's two terms fitted apart
    # 0.006-0.009 (0.21-0.34); particle_free_space 0.008-0.011 (0.21-0.31); the
    # factor by the loops' likelihood, their shared walk one witness ('walk', the
    # default since session 29) 0.0040-0.0061 (0.14-0.28), 0.0041-0.0062 (0.15-0.28)
    # with the calibration by the loops, its factor 0.01-0.25
    assert ate(out) < 0.6 * ate(traj)
    if from_loops and noise in ('scale', 'walk'):
        assert st['odometry_loop_scale'] < 1.0
    if noise == 'ml':
        assert 'odometry_loop_scale' not in st and st['odometry_loop_noise'][0] < 0.3
    if calibration == 'loops':
        gain_c, drift_c = st['odometry_loop_calibration']
        assert abs(gain_c) < 0.005 and abs(drift_c) < 0.002
    if calibration == 'solution':
        scale, gain, drift = st['odometry_solution_calibration']
        assert scale == pytest.approx(1 / 1.03, abs=0.005)   # measured 0.9685-0.9699
        assert gain == pytest.approx(1 / 1.01, abs=0.005)    # 0.9873-0.9891
        assert drift == pytest.approx(-0.01, abs=0.0025)     # -0.0091..-0.0096


def test_without_a_loop_the_trajectory_is_left_as_the_filter_made_it():
    # a straight 40-scan drive never comes back: no loop edge, so the odometry
    # (biased 5 % here) must not re-weigh the filter's increments on its own
    rng = np.random.default_rng(4)
    truth = np.array([[0.4 * k, 0.0, 0.0] for k in range(40)])
    odom = truth * [1.05, 1.0, 1.0] + rng.normal(0.0, 0.01, truth.shape)
    points = [_box_points(rng) for _ in truth]
    x, st = close_loops(truth, points, LoopClosureParams(), odometry=odom)
    assert st['tried'] == 0 and st['loops'] == 0
    assert np.array_equal(x, truth)


def test_a_point_is_in_view_on_a_beam_short_of_its_return():
    # one scan from (1, 0) facing +y: a wall at y = 5 seen over bearings 60..120 deg
    bearings = np.radians(np.arange(60.0, 120.5, 1.0))
    pose = np.array([1.0, 0.0, math.pi / 2])
    wall = np.stack([1.0 + 5.0 / np.tan(bearings), np.full(len(bearings), 5.0)], 1)
    scan = _in_frame(wall, pose)             # its end points in its own frame
    # the points are in the world's frame, where the scan sits at ``pose``
    pts = np.array([[1.0, 3.0],      # in front of the wall, on a beam: seen
                    [1.2, 5.2],      # 0.2 m behind it, within the slack: seen
                    [1.0, 6.0],      # 1 m behind the wall: hidden
                    [6.0, 0.5],      # no beam that way (bearing 6 deg): unseen
                    [1.0, -3.0]])    # behind the laser
    seen = in_view(pts, pose[None, :], [scan], 0, 1, [0.0, 0.0, 0.0], slack=0.3)
    assert seen.tolist() == [True, True, False, False, False]
    # the same points seen from a frame moved and turned: the same answer
    frame = np.array([2.0, -1.0, 0.7])
    moved = _in_frame(pts, frame)
    assert in_view(moved, pose[None, :], [scan], 0, 1, frame, slack=0.3).tolist() == \
        seen.tolist()
    # returns just past the +-pi seam (bearings 180.5..239.5 deg): a point at 179.8 deg
    # is half a beam from the first of them, across the seam
    back = np.radians(np.arange(180.5, 240.0, 1.0))
    ring = np.stack([4.0 * np.cos(back), 4.0 * np.sin(back)], 1)
    at = np.array([[-3.0, 0.01], [-3.0, -0.5], [-3.0, 0.5], [3.0, 0.0]])
    assert in_view(at, np.zeros((1, 3)), [ring], 0, 1, [0.0, 0.0, 0.0],
                   slack=0.3).tolist() == [True, True, False, False]


@pytest.mark.parametrize('seed', range(5, 10))
def test_a_revisit_facing_another_way_scores_high_on_what_both_could_see(seed):
    # two 180-deg scans in a corner of the default world, 0.22 m and 92 deg apart: the
    # query sees walls the target's scan could not; only the shared part counts
    world = load_world()
    rng = np.random.default_rng(seed)
    angles = np.radians(np.arange(-90.0, 90.5, 1.0))
    geo = LaserGeometry.from_pose(angles, synthetic.LASER_X)
    tp, qp = np.array([3.0, 3.0, 0.0]), np.array([3.2, 3.1, 1.6])
    target, query = (scan_points(synthetic.laser_scan(world, p, noise=0.01, rng=rng, angles=angles),
                                 geo, synthetic.RANGE_MIN, synthetic.RANGE_MAX, 30.0)
                     for p in (tp, qp))
    true = relative(tp, qp)
    lp = LoopClosureParams()
    pose, full, _, _ = match_correlative(query, target, true + [0.2, -0.1, 0.03], lp)

    def seen(p):
        return in_view(p, np.zeros((1, 3)), [target], 0, 1, np.zeros(3), lp.view_slack)
    s_match, n_match = score_in_view(query, pose, target, seen, lp)
    s_shifted, _ = score_in_view(query, true + [0.0, -0.3, 0.0], target, seen, lp)
    # measured, rng seeds 5-14: the match 1-43 mm off; the mean over all query points
    # 0.26-0.29, under min_score; over the 19-22 in view 0.92-0.96 at the match and
    # 0.07-0.17 with the query 0.3 m off sideways
    assert np.hypot(*(pose[:2] - true[:2])) < 0.06
    assert full < lp.min_score
    assert s_match > 0.85 and n_match >= 15
    assert s_shifted < 0.3


@pytest.mark.parametrize('jump_deg', [6.0, 11.0])
def test_a_filter_jump_the_odometry_contradicts_is_left_out(jump_deg):
    # the filter's trajectory has one pose turned by jump_deg and shifted 0.2 m (a scan
    # matched into the wrong place, then back); the odometry is good there
    truth = _square()
    rng = np.random.default_rng(6)
    odom = _noisy_odometry(truth, 0.01, 0.001, 0.01, rng)
    poses = truth + rng.normal(0.0, 1.0, truth.shape) * [0.01, 0.01, 0.002]
    poses[17] = compose(poses[17], [0.2, 0.0, math.radians(jump_deg)])
    empty = [np.zeros((0, 2))] * len(truth)      # no scans: no loop edge either way
    x_off, _ = close_loops(poses, empty, LoopClosureParams(gate_sequential=False),
                           odometry=odom)
    x_on, st = close_loops(poses, empty, LoopClosureParams(), odometry=odom)
    err = lambda x: math.degrees(abs(x[17, 2] - truth[17, 2]))
    # measured: ungated, the jump stays (no loop: the filter's trajectory as it was);
    # gated, the two increments around pose 17 are left out and it follows the odometry
    assert st['sequential_gated'] == 2
    assert err(x_off) > jump_deg - 1.0
    assert err(x_on) < 1.0


def _square_with_drawn_steps():
    """The square's truth, its odometry (1 %, 0.001 rad/m, 1 %) and a filter's
    trajectory whose poses 10-19 are the motion model's draws: the odometry's
    increments plus 1.5 deg of sampled heading noise each; the rest matched (5 mm,
    0.06 deg of jitter per step)."""
    truth = _square()
    rng = np.random.default_rng(3)
    odom = _noisy_odometry(truth, 0.01, 0.001, 0.01, rng)
    u = relative(truth[:-1], truth[1:]) + rng.normal(0.0, 1.0, (len(truth) - 1, 3)) * [
        0.005, 0.005, 0.001]
    drawn = np.arange(9, 19)                     # the increments into poses 10..19
    u[drawn] = relative(odom[:-1], odom[1:])[drawn]
    u[drawn, 2] += rng.normal(0.0, math.radians(1.5), len(drawn))
    poses = [truth[0]]
    for step in u:
        poses.append(compose(poses[-1], step))
    return truth, odom, np.array(poses)


def test_the_filters_steps_into_unmatched_poses_are_left_out():
    # poses 10-19 of the filter's trajectory are the motion model's draws (their matches
    # scored under minimumScore): the odometry's increments plus 1.5 deg of sampled
    # heading noise each, which turn the rest of the square with them; the odometry is
    # good there and the filter's matched steps are good everywhere else
    truth, odom, poses = _square_with_drawn_steps()
    matched = np.ones(len(truth), bool)
    matched[10:20] = False
    empty = [np.zeros((0, 2))] * len(truth)      # no scans: no loop edge either way
    # the odometry's stds given: four corner turns are too few to calibrate its turn gain
    sig = (0.01, 0.001, 0.001, 0.01)
    lp = LoopClosureParams(gate_sequential=False)
    x_all, _ = close_loops(poses, empty, lp, odometry=odom, odometry_sigma=sig)
    x_out, st = close_loops(poses, empty, lp, odometry=odom, odometry_sigma=sig, matched=matched)
    x_kept, st_kept = close_loops(poses, empty, LoopClosureParams(gate_sequential=False,
                                                                  drop_unmatched=False),
                                  odometry=odom, odometry_sigma=sig, matched=matched)
    tail = lambda x: math.degrees(np.abs(wrap_angle(x[20:, 2] - truth[20:, 2])).mean())
    assert st['unmatched'] == 10 and st_kept.get('unmatched', 0) == 0
    # measured: the draws' walk turns the rest by 3.7 deg (kept: the trajectory as the
    # filter made it); left out, the odometry's increments carry it (1.0 deg)
    assert tail(x_all) > 2.0
    assert np.allclose(x_kept, x_all)
    assert tail(x_out) < 0.5 * tail(x_all)
    with pytest.raises(ValueError, match='matched flags'):
        close_loops(poses, empty, lp, odometry=odom, matched=matched[:-1])


def _biased_odometry(truth, scale, gain, drift):
    """Odometry whose increments are the true ones seen by a mis-set wheel radius
    (translation x 1/scale), wheel base (turns x 1/gain) and a heading drift (rad per m)
    that calibrate_odometry must take out."""
    u = relative(truth[:-1], truth[1:])
    dist = np.hypot(u[:, 0], u[:, 1])
    ub = np.column_stack([u[:, :2] / scale, (u[:, 2] - drift * dist) / gain])
    od = [truth[0]]
    for step in ub:
        od.append(compose(od[-1], step))
    return np.array(od)


@pytest.mark.parametrize('scale, gain, drift', [(1.02, 0.97, 0.002), (0.99, 1.03, -0.001)])
def test_the_odometrys_bias_is_fitted_to_the_filters_trajectory(scale, gain, drift):
    # a drive of many small turns (as a recorded log has): the filter's trajectory is
    # the truth with 1 cm and 0.2 deg of jitter per pose and one 0.5 m jump
    rng = np.random.default_rng(5)
    n = 400
    truth = [np.zeros(3)]
    for k in range(n):
        truth.append(compose(truth[-1], [0.1, 0.0, 0.15 * math.sin(k / 15.0)]))
    truth = np.array(truth)
    poses = truth + rng.normal(0.0, 1.0, truth.shape) * [0.01, 0.01, math.radians(0.2)]
    poses[200:, :2] += 0.5
    od = _biased_odometry(truth, scale, gain, drift)
    od_cal, (s_fit, g_fit, d_fit) = calibrate_odometry(poses, od)
    # measured over the jitter's seeds 0-4, both cases: scale off by at most 0.0021, gain
    # by 0.0014, drift by 0.0007 rad/m; the calibrated odometry's largest position error
    # 0.6-8.5 % of the biased one's
    assert s_fit == pytest.approx(scale, abs=0.005)
    assert g_fit == pytest.approx(gain, abs=0.005)
    assert d_fit == pytest.approx(drift, abs=0.001)
    err = np.hypot(*(od_cal[:, :2] - od_cal[0, :2] - (truth[:, :2] - truth[0, :2])).T)
    assert err.max() < 0.1 * np.hypot(*(od[:, :2] - truth[:, :2]).T).max()


def test_a_few_turns_do_not_calibrate_the_turn_gain():
    # a square's four corners are all the turning there is; beside the filter's drawn
    # steps (1.5 deg of noise each) their residuals are beyond the trim and all four go
    truth, od, poses = _square_with_drawn_steps()
    od_cal, (s_fit, g_fit, d_fit) = calibrate_odometry(poses, od)
    assert g_fit == 1.0 and abs(s_fit - 1.0) < 0.02 and abs(d_fit) < 0.01
    herr = lambda x: math.degrees(np.abs(wrap_angle(x[:, 2] - truth[:, 2])).max())
    assert herr(od_cal) <= herr(od) + 1.0        # measured: 1.54 against 1.42 deg
    # measured without the guard (min_turn 0): a gain of -0.62 from what the trim
    # leaves, which turns each corner the wrong way (the heading 200+ deg off)
    od_any, (_, g_any, _) = calibrate_odometry(poses, od, min_turn=0.0)
    assert g_any < 0.5 and herr(od_any) > 90.0


def test_fused_poses_are_the_inverse_variance_average():
    a = np.array([[1.0, 0.0, 0.10], [0.5, 0.2, math.pi - 0.01]])
    b = np.array([[0.8, 0.2, 0.00], [0.5, 0.2, -math.pi + 0.01]])
    # equal variances: the midpoint, the heading averaged across +-pi
    out = fuse_poses(a, b, [[0.01, 4e-4]] * 2, [[0.01, 4e-4]] * 2)
    assert np.allclose(out[0], [0.9, 0.1, 0.05])
    assert abs(abs(out[1, 2]) - math.pi) < 1e-9
    # b's variance 9x a's: 0.9 of the way to a; a zero variance is taken as it is
    out = fuse_poses(a, b, [[0.01, 4e-4]] * 2, [[0.09, 3.6e-3]] * 2)
    assert np.allclose(out[0], [0.98, 0.02, 0.09])
    assert np.allclose(fuse_poses(a, b, [[0.0, 0.0]] * 2, [[0.09, 3.6e-3]] * 2), a)


def test_odometry_noise_also_measures_the_filters_own_jitter():
    rng = np.random.default_rng(1)
    truth = [np.zeros(3)]
    for _ in range(600):
        truth.append(compose(truth[-1], [rng.uniform(0.3, 0.5), 0.0, rng.uniform(-0.5, 0.5)]))
    truth = np.array(truth)
    odom = _noisy_odometry(truth, 0.02, 0.002, 0.02, rng)
    poses = truth + rng.normal(0.0, 1.0, truth.shape) * [0.02, 0.02, 0.005]
    odo, (fxy, fth) = odometry_noise(poses, odom, with_filter=True)
    assert odo == odometry_noise(poses, odom)
    # an increment's error from independent pose errors: sqrt(2) x theirs. Measured
    # over rng seeds 0-4 and the three odometries of the test above (this jitter):
    # xy 0.91-1.14 x, theta 0.67-1.11 x, and once 0.13, once 0 (theta is not
    # identifiable when the odometry's rotation noise hides it; the layout then
    # falls back to the filter's own)
    assert fxy == pytest.approx(0.02 * math.sqrt(2), rel=0.2)
    assert fth == pytest.approx(0.005 * math.sqrt(2), rel=0.4)


def _jittering_filter(truth, rng, jitter_xy):
    """A filter's trajectory along ``truth``: the true increments with a heading walk
    of 0.006 rad per scan, each pose then jittered by ``jitter_xy`` m and 0.02 rad."""
    filt = [truth[0]]
    for u in relative(truth[:-1], truth[1:]):
        filt.append(compose(filt[-1], u + [0.0, 0.0, rng.normal(0.0, 0.006)]))
    return np.array(filt) + rng.normal(0.0, 1.0, truth.shape) * [jitter_xy, jitter_xy, 0.02]


def test_a_jittering_filter_is_matched_on_the_fused_layout():
    # the filter: the true increments with a heading walk (0.006 rad per scan) and each
    # pose jittered by 4 cm and 1.1 deg, as the real logs' filter steps are locally
    # worse than their odometry (docs/slam.md, session 11); the odometry: 1 % scale
    # and 0.002 rad/m of drift. Matching neighbourhoods laid out by the filter's own
    # poses bends them; laid out by the fused relative poses they are nearer the truth
    truth, odom, points = _corridor_loop((0.01, 0.01), 0.002)
    ate = lambda est: _ate(est, truth)
    ratio = []
    for seed in range(6):
        filt = _jittering_filter(truth, np.random.default_rng(seed), 0.04)
        # the layouts alone: the odometry weighed as odometry_noise measured it, each
        # edge as first matched (the figures below were measured so, before
        # odometry_from_loops and rematch)
        x_est, _ = close_loops(filt, points, LoopClosureParams(layout='estimate',
                                                               odometry_from_loops=False,
                                                               rematch=False),
                               odometry=odom)
        x_fus, st = close_loops(filt, points, LoopClosureParams(layout='fused',
                                                                odometry_from_loops=False),
                                odometry=odom)
        # measured over seeds 0-9: the filter's jitter 0.049-0.059 m (true 0.057);
        # ATE: fused / estimate 0.32-0.96 (mean 0.64), fused / filter 0.10-0.43
        assert 0.045 < st['filter_sigma'][0] < 0.065
        assert ate(x_fus) < 0.4 * ate(filt)
        ratio.append(ate(x_fus) / ate(x_est))
    # seeds 0-5: 0.58, 0.72, 0.78, 0.32, 0.46, 0.59
    assert max(ratio) < 1.0 and np.mean(ratio) < 0.75


def test_the_loop_edges_are_matched_again_on_the_solution():
    # the filter as in the fused-layout test (a heading walk of 0.006 rad per scan, each
    # pose jittered by 2 cm and 1.1 deg): the first round lays each loop match's scans
    # out by the filter's poses, which bends them, and the edges inherit the bend; the
    # later rounds match them again on the last solution (LoopClosureParams.rematch)
    truth, odom, points = _corridor_loop((0.01, 0.01), 0.002)
    ate_ratio, err = [], {False: [], True: []}
    for seed in range(4):
        filt = _jittering_filter(truth, np.random.default_rng(seed), 0.02)
        ate = {}
        for rematch in (False, True):
            # the solution's layout alone (the odometry's: the next test); the
            # translation's stds as measured: scaled by the loops (the default since
            # session 25) the first solution holds the odometry's layout closer and
            # the rematch gains less on it (seeds 0-3: the edges' median heading
            # error 1.13 -> 1.03 deg, ATE ratio still under 0.85 on average). The
            # odometry's factor by the edges' median chi^2, as measured ('scale'): by
            # their likelihood (the default since session 29) the rematch still gains
            # (seeds 0-9: ATE ratio 0.56-1.13, mean 0.79; the edges' median heading
            # error 1.25 -> 0.99 deg, lower on 7 of 10) but not on seeds 0-3's edges
            # (1.26 -> 1.26 deg)
            x, st = close_loops(filt, points,
                                LoopClosureParams(rematch=rematch, rematch_odometry=False,
                                                  translation_from_loops=False,
                                                  loop_noise='scale'),
                                odometry=odom)
            assert (st['rematched'] > 0) == rematch
            i, j, z = st['loop_edges']
            assert len(i) == st['loops'] >= 8
            e = wrap_angle(z[:, 2] - relative(truth[i], truth[j])[:, 2])
            err[rematch].append(np.degrees(np.median(np.abs(e))))
            ate[rematch] = _ate(x, truth)
        ate_ratio.append(ate[True] / ate[False])
    # measured over seeds 0-9: ATE rematched / first match 0.42-0.91 (mean 0.75; seeds
    # 0-3: 0.77, 0.91, 0.70, 0.60); the kept edges' median heading error 0.58-1.90 deg
    # first matched, 0.15-1.27 matched again, lower on 10 of 10 (seeds 0-3: mean 1.08
    # -> 0.82 deg)
    assert max(ate_ratio) < 1.0 and np.mean(ate_ratio) < 0.85
    assert np.mean(err[True]) < 0.85 * np.mean(err[False])


def test_the_loop_edges_are_matched_again_on_the_odometrys_layout():
    # the corridor loop, the filter as above (a heading walk and each pose jittered by
    # 2 cm and 1.1 deg), fair odometry (1 % scale, 0.002 rad/m): the solution's layout
    # keeps part of the filter's bend, the odometry's does not
    truth, odom, points = _corridor_loop((0.01, 0.01), 0.002)
    err, ate = {False: [], True: []}, {False: [], True: []}
    for seed in range(4):
        filt = _jittering_filter(truth, np.random.default_rng(seed), 0.02)
        for on in (False, True):
            x, st = close_loops(filt, points, LoopClosureParams(rematch_odometry=on),
                                odometry=odom)
            assert (st['rematched_odometry'] > 0) == on
            i, j, z = st['loop_edges']
            e = wrap_angle(z[:, 2] - relative(truth[i], truth[j])[:, 2])
            err[on].append(np.degrees(np.median(np.abs(e))))
            ate[on].append(_ate(x, truth))
    # measured over seeds 0-7: the kept edges' median heading error 0.15-1.27 deg on
    # the solution's layout alone, 0.04-0.35 with the odometry's (ratio 0.13-0.43);
    # ATE ratio 0.53-1.14, mean 0.87 (seeds 0-3: 0.96, 0.83, 1.14, 0.87)
    assert all(b < 0.5 * a for a, b in zip(err[False], err[True]))
    assert np.mean(np.array(ate[True]) / ate[False]) < 1.0


def test_a_jittering_odometrys_layout_is_not_kept():
    # a precise filter (1 cm, 0.1 deg per pose) and odometry that jitters per pose
    # (3 cm, 2.9 deg): laid out by the odometry the scans blur and score lower, so the
    # edges stay as the solution's layout matched them
    truth, odom, points = _corridor_loop((0.01, 0.01), 0.002)
    for seed in range(3):
        rng = np.random.default_rng(seed)
        filt = truth + rng.normal(0, 1, truth.shape) * [0.01, 0.01, 0.002]
        odj = odom + rng.normal(0, 1, truth.shape) * [0.03, 0.03, 0.05]
        x0, st0 = close_loops(filt, points, LoopClosureParams(rematch_odometry=False),
                              odometry=odj)
        x1, st1 = close_loops(filt, points, LoopClosureParams(rematch_odometry=True),
                              odometry=odj)
        # measured over seeds 0-5: 0-1 of 13-17 edges replaced, ATE ratio 1.00-1.02
        # (session 19, before filter_from_loops: 0-2 of 12-19). The graph itself is
        # 5-9x worse than this filter here, 0.075-0.125 m: a per-pose jitter is not in
        # the odometry's noise model, and where the loops scale the odometry down
        # (seeds 2, 3, 5) the filter's steps lose weight too (docs/slam.md, session 20)
        assert st1['rematched_odometry'] <= 0.15 * st1['loops']
        assert _ate(x1, truth) < 1.05 * _ate(x0, truth)


def test_the_filters_heading_std_is_the_walk_the_loops_leave_to_it():
    # the fitted walk holds both sources' variances; the loops' share is the odometry's
    total = np.array([0.010, 0.005, 0.002])
    odometry = np.array([0.006, 0.005, 0.003])
    assert np.allclose(filter_heading_stds(total, odometry, 0.001), [0.008, 0.001, 0.001])
    assert np.allclose(filter_heading_stds(total, 0.5 * total, 0.0), np.sqrt(0.75) * total)


def _walking_filter(truth, rng, walk, walk_xy=0.01):
    """A filter's trajectory along ``truth``: each true increment ``walk_xy`` m off per
    axis and turned by a heading error of std ``walk`` rad, the errors adding up (a
    walk)."""
    filt = [truth[0]]
    for u in relative(truth[:-1], truth[1:]):
        filt.append(compose(filt[-1], u + rng.normal(0.0, 1.0, 3) * [walk_xy, walk_xy, walk]))
    return np.array(filt)


def test_the_filters_steps_are_weighed_by_the_walk_the_loops_leave_to_it():
    # a filter whose steps turn by 0.02 rad each (the shared logs' filters are 0.7-1.4
    # deg off per step, sigma_seq_theta says 0.43) and odometry that is better per
    # step (0.01 rad/m): odometry_noise fits their heading walk together and gives it
    # to the odometry; the loops scale the odometry's share down and the rest is the
    # filter's (LoopClosureParams.filter_from_loops)
    truth, _, points = _corridor_loop((0.01, 0.01), 0.002)
    ratio, fth = [], []
    for seed in range(4):
        rng = np.random.default_rng(seed)
        odom = _noisy_odometry(truth, 0.01, 0.01, 0.01, rng)
        filt = _walking_filter(truth, rng, 0.02)
        # the translation's stds as measured on both sides: scaled by the loops too
        # (the default since session 25), they take the filter's walk off the
        # odometry as well, and filter_from_loops adds less on top (seeds 0-7: ratio
        # 0.67-1.05, mean 0.90)
        lp = LoopClosureParams(translation_from_loops=False)
        x0, st0 = close_loops(filt, points, dataclasses.replace(lp, filter_from_loops=False),
                              odometry=odom)
        x1, st1 = close_loops(filt, points, lp, odometry=odom)
        assert 'filter_theta_rms' not in st0 and st1['loops'] >= 8
        fth.append(st1['filter_theta_rms'])
        ratio.append(_ate(x1, truth) / _ate(x0, truth))
    # measured over seeds 0-7: the filter's heading std 0.0098-0.0230 rad (true 0.02;
    # 0.0098 where the loops scaled the odometry by 0.86 only; seeds 0-3 mean 0.0169);
    # ATE ratio 0.63-1.04, mean 0.86 (seeds 0-3: 0.76, 0.83, 0.63, 0.73; the graph is
    # 1-3.5 cm off either way here)
    assert 0.7 * 0.02 < np.mean(fth) < 1.2 * 0.02
    assert max(ratio) < 1.0 and np.mean(ratio) < 0.85


def test_the_odometrys_translation_stds_are_scaled_by_the_loops_too():
    # a filter whose steps walk 3 cm per axis and 0.02 rad (the shared logs' filters
    # are 3-5 cm and 0.6-1.2 deg off the reference per step) beside odometry of 1 % per
    # m: odometry_noise gives the filter's xy walk to the odometry (0.054-0.088 m per m
    # fitted here) as it gives it the heading's; the loops' factor for the heading
    # scales the translation's stds too (LoopClosureParams.translation_from_loops)
    truth, _, points = _corridor_loop((0.01, 0.01), 0.002)
    ratio = []
    for seed in range(4):
        rng = np.random.default_rng(seed)
        odom = _noisy_odometry(truth, 0.01, 0.01, 0.01, rng)
        filt = _walking_filter(truth, rng, 0.02, walk_xy=0.03)
        # the weak band off on both sides: the factor alone (with it, seed 1's weak
        # candidates are matched again on the later rounds' solutions and pass as
        # strong ones, none through the gate: 0.056 -> 0.036 m without the factor,
        # 0.052 -> 0.038 with it, ratio 1.05; seeds 0, 2, 3 unchanged)
        x0, st0 = close_loops(filt, points, LoopClosureParams(translation_from_loops=False,
                                                              weak_view_score=None),
                              odometry=odom)
        x1, st1 = close_loops(filt, points, LoopClosureParams(weak_view_score=None),
                              odometry=odom)
        assert st0['loops'] >= 8 and st1['loops'] >= 8 and st1['odometry_loop_scale'] < 1.0
        ratio.append(_ate(x1, truth) / _ate(x0, truth))
    # measured over seeds 0-7: ATE ratio 0.31-0.93 (seeds 0-3: 0.31, 0.93, 0.41, 0.52);
    # with the filter walking 1 cm per axis instead, level: 0.66-1.21, mean 1.01
    assert max(ratio) < 1.0 and np.mean(ratio) < 0.75


def test_the_layout_must_be_known():
    with pytest.raises(ValueError, match='layout'):
        LoopClosureParams(layout='filter')
    with pytest.raises(ValueError, match='odometry_calibration'):
        LoopClosureParams(odometry_calibration='reference')
    with pytest.raises(ValueError, match='loop_noise'):
        LoopClosureParams(loop_noise='filter')


@pytest.mark.parametrize('k, jitter', [(0.0, 0.0), (0.3, 0.0), (1.0, 0.0), (3.0, 0.0), (0.0, 0.04)])
def test_the_odometrys_heading_error_is_measured_on_the_loop_edges(k, jitter):
    # the odometry's true heading walk is k x the model handed in (0.002 rad/m, 0.02
    # rad/rad), each of its poses jittered by ``jitter`` rad besides; 40 loop edges
    # 20-100 steps long, measured to 0.005 rad
    scales = []
    for seed in range(10):
        rng = np.random.default_rng(seed)
        truth = [np.zeros(3)]
        for _ in range(400):
            truth.append(compose(truth[-1], [rng.uniform(0.3, 0.5), 0.0, rng.uniform(-0.5, 0.5)]))
        truth = np.array(truth)
        od = _noisy_odometry(truth, 0.02 * k, 0.002 * k, 0.02 * k, rng)
        od[:, 2] += rng.normal(0.0, 1.0, len(od)) * jitter
        u = relative(od[:-1], od[1:])
        sth = 0.002 * np.hypot(u[:, 0], u[:, 1]) + 0.02 * np.abs(u[:, 2])
        i = rng.integers(0, 300, 40)
        j = i + rng.integers(20, 100, 40)
        z = relative(truth[i], truth[j]) + rng.normal(0.0, 1.0, (40, 3)) * [0.03, 0.03, 0.005]
        scales.append(odometry_scale_from_loops(od, i, j, z, sth, 0.005))
    # measured over seeds 0-19: k 0 -> 0.00-0.12; 0.3 -> 0.13-0.47; 1 -> 0.49-1.80;
    # 3 -> 1.19-5.33 (medians 1.03-1.10 k; the median of 40 chi^2 values). The
    # jittering odometry: 0.63-1.47, the loops do not vouch for it
    if jitter > 0:
        assert min(scales) > 0.6
    elif k == 0.0:
        assert max(scales) < 0.15
    else:
        assert 0.35 * k < min(scales) and max(scales) < 2.0 * k   # measured 0.40-1.80 k
        assert 0.75 * k < np.median(scales) < 1.33 * k


def _one_revisit_many_edges(rng):
    """Odometry (gmapping's noise, 0.002 rad/m and 0.02 rad/rad of heading) on a
    600-step drive, its per-step heading stds handed in at twice the truth, and 50
    loop edges measured to 0.005 rad: one revisit matched 40 times (poses 0-39 against
    300-339, the walk between them shared) and ten revisits matched once each."""
    truth = [np.zeros(3)]
    for _ in range(600):
        truth.append(compose(truth[-1], [rng.uniform(0.3, 0.5), 0.0, rng.uniform(-0.5, 0.5)]))
    truth = np.array(truth)
    od = _noisy_odometry(truth, 0.02, 0.002, 0.02, rng)
    u = relative(od[:-1], od[1:])
    sth = 2.0 * (0.002 * np.hypot(u[:, 0], u[:, 1]) + 0.02 * np.abs(u[:, 2]))
    i = np.concatenate([np.arange(40), 350 + 25 * np.arange(10)])
    j = np.concatenate([300 + np.arange(40), 350 + 25 * np.arange(10) + 20])
    z = relative(truth[i], truth[j]) + rng.normal(0.0, 1.0, (50, 3)) * [0.03, 0.03, 0.005]
    return od, i, j, z, sth


def test_a_revisit_matched_many_times_is_one_witness_of_the_odometrys_noise():
    # the true factor is 0.5. Measured over seeds 0-39: the median chi^2 of the edges
    # (the one revisit's 40 edges are its median) 0.09-1.92, |log error| median 0.51;
    # the likelihood with the walk the edges share 0.33-0.66, median 0.14, closer on
    # 35 of 40
    med, lik = [], []
    for seed in range(20):
        od, i, j, z, sth = _one_revisit_many_edges(np.random.default_rng(seed))
        med.append(odometry_scale_from_loops(od, i, j, z, sth, 0.005))
        lik.append(odometry_scale_by_likelihood(od, i, j, z, sth, 0.005))
    med, lik = np.array(med), np.array(lik)
    assert 0.3 < lik.min() and lik.max() < 0.7
    assert np.median(np.abs(np.log(lik / 0.5))) < 0.25
    assert np.median(np.abs(np.log(med / 0.5))) > 0.35     # what the one witness costs
    assert (np.abs(np.log(lik / 0.5)) < np.abs(np.log(med / 0.5))).sum() >= 14


def test_the_likelihood_scale_leaves_out_wrong_and_removed_edges():
    od, i, j, z, sth = _one_revisit_many_edges(np.random.default_rng(5))
    clean = odometry_scale_by_likelihood(od, i, j, z, sth, 0.005)
    z[40:43, 2] += 0.5          # 3 single revisits 29 deg off: untrimmed, 2.19 against 0.35
    assert odometry_scale_by_likelihood(od, i, j, z, sth, 0.005) == pytest.approx(clean, rel=0.35)
    assert odometry_scale_by_likelihood(od, i, j, z, sth, 0.005, removed=range(40, 43)) \
        == pytest.approx(clean, rel=0.35)
    assert odometry_scale_by_likelihood(od, i, j, z, sth, 0.005, removed=range(50)) == 1.0


def test_the_heading_recalibration_scales_the_turns_and_adds_the_drift():
    rng = np.random.default_rng(3)
    od = [np.zeros(3)]
    for _ in range(50):
        od.append(compose(od[-1], [rng.uniform(0.2, 0.6), rng.uniform(-0.05, 0.05),
                                   rng.uniform(-0.4, 0.4)]))
    od = np.array(od)
    assert np.allclose(recalibrate_heading(od, 0.0, 0.0), od, atol=1e-9)
    re = recalibrate_heading(od, 0.05, 0.002)
    u, v = relative(od[:-1], od[1:]), relative(re[:-1], re[1:])
    assert np.allclose(v[:, :2], u[:, :2], atol=1e-9)           # the translations are kept
    assert np.allclose(v[:, 2], 1.05 * u[:, 2] + 0.002 * np.hypot(u[:, 0], u[:, 1]), atol=1e-9)


def _laps(rng, n=400, lap=80):
    """A drive around a circuit of ``lap`` steps (0.3-0.5 m, turning 2 pi / lap +- 0.2 rad)."""
    truth = [np.zeros(3)]
    for _ in range(n):
        truth.append(compose(truth[-1], [rng.uniform(0.3, 0.5), 0.0,
                                         2 * np.pi / lap + rng.uniform(-0.2, 0.2)]))
    return np.array(truth)


def _lap_heading_bias(od, truth, lap=80):
    """The odometry's mean heading error over one lap (rad): its systematic part."""
    t = np.arange(len(truth) - lap)
    e = relative(od[t], od[t + lap])[:, 2] - relative(truth[t], truth[t + lap])[:, 2]
    return float(np.mean(np.arctan2(np.sin(e), np.cos(e))))


@pytest.mark.parametrize('gain, drift, wrong', [(0.0, 0.0, 0), (0.02, 0.0, 0), (0.0, 0.003, 0),
                                                (-0.02, 0.003, 0), (0.0, 0.0, 3)])
def test_the_odometrys_turn_gain_and_drift_are_corrected_by_the_loop_edges(gain, drift, wrong):
    # odometry with gmapping's noise (0.002 rad/m, 0.02 rad/rad) and a systematic turn
    # gain and heading drift; 40 loop edges of 1-3 laps, measured to 0.005 rad, the
    # first ``wrong`` of them 0.5 rad off. On a circuit the gain and the drift are
    # nearly one direction (the turn per metre is constant), so what is checked is
    # the heading error they make per lap
    before, after = [], []
    for seed in range(10):
        rng = np.random.default_rng(seed)
        truth = _laps(rng)
        od = recalibrate_heading(_noisy_odometry(truth, 0.02, 0.002, 0.02, rng), gain, drift)
        u = relative(od[:-1], od[1:])
        sth = 0.002 * np.hypot(u[:, 0], u[:, 1]) + 0.02 * np.abs(u[:, 2])
        i = rng.integers(0, 150, 40)
        j = i + 80 * rng.integers(1, 4, 40) + rng.integers(-2, 3, 40)
        z = relative(truth[i], truth[j]) + rng.normal(0.0, 1.0, (40, 3)) * [0.03, 0.03, 0.005]
        z[:wrong, 2] += 0.5
        g, dr = heading_calibration_from_loops(od, i, j, z, sth, 0.005)
        before.append(_lap_heading_bias(od, truth))
        after.append(_lap_heading_bias(recalibrate_heading(od, g, dr), truth))
    # measured over seeds 0-19, |bias| per lap after: at most 0.009 (no systematic
    # error), 0.014 (gain 0.02, before 0.11-0.15), 0.016 (drift 0.003, before
    # 0.08-0.11), 0.012 (both), 0.010 (no systematic error, 3 wrong edges)
    assert np.max(np.abs(after)) < 0.02
    if gain or drift:
        assert np.median(np.abs(after)) < 0.25 * np.median(np.abs(before))


def test_loop_edges_from_one_revisit_are_one_witness():
    # 40 copies of one loop edge share the odometry's walk: together they say what
    # the one edge says, not 40 times as much against the prior
    rng = np.random.default_rng(0)
    truth = _laps(rng)
    od = recalibrate_heading(_noisy_odometry(truth, 0.02, 0.002, 0.02, rng), 0.02, 0.003)
    u = relative(od[:-1], od[1:])
    sth = 0.002 * np.hypot(u[:, 0], u[:, 1]) + 0.02 * np.abs(u[:, 2])
    i, j = np.array([20]), np.array([180])
    z = relative(truth[i], truth[j])
    one = heading_calibration_from_loops(od, i, j, z, sth, 0.005)
    many = heading_calibration_from_loops(od, i.repeat(40), j.repeat(40), z.repeat(40, 0), sth, 0.005)
    assert np.allclose(many, one, rtol=0.02)
    assert abs(one[0]) > 1e-3                       # and the one edge does correct


def test_without_usable_loop_edges_the_heading_calibration_is_left_alone():
    od = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.1], [2.0, 0.1, 0.2]])
    sth = np.full(2, 0.01)
    assert heading_calibration_from_loops(od, [0], [2], [[2.0, 0.1, 0.5]], sth, 0.01,
                                          removed=[0]) == (0.0, 0.0)


def _straights_and_turns(rng, n=400):
    """Stretches of 10 straight steps (0.3-0.5 m) and of 10 turns on the spot (+-0.6
    rad): a drive on which the per-metre and the per-radian heading noise differ."""
    truth = [np.zeros(3)]
    for t in range(n):
        if (t // 10) % 2 == 0:
            u = [rng.uniform(0.3, 0.5), 0.0, rng.uniform(-0.02, 0.02)]
        else:
            u = [rng.uniform(0.0, 0.05), 0.0, rng.uniform(-0.6, 0.6)]
        truth.append(compose(truth[-1], u))
    return np.array(truth)


def _heading_noise_case(rng, kc, kd):
    """Odometry (N, 3) on _straights_and_turns with heading noise kc x 0.005 rad/m and
    kd x 0.02 rad/rad, 40 loop edges i -> j 20-100 steps long measured to 0.005 rad (z),
    and the per-metre and per-radian parts of the model handed in (0.005, 0.02)."""
    truth = _straights_and_turns(rng)
    od = _noisy_odometry(truth, 0.02, 0.005 * kc, 0.02 * kd, rng)
    u = relative(od[:-1], od[1:])
    i = rng.integers(0, 300, 40)
    j = i + rng.integers(20, 100, 40)
    z = relative(truth[i], truth[j]) + rng.normal(0.0, 1.0, (40, 3)) * [0.03, 0.03, 0.005]
    return od, i, j, z, 0.005 * np.hypot(u[:, 0], u[:, 1]), 0.02 * np.abs(u[:, 2])


@pytest.mark.parametrize('kc, kd', [(1.0, 1.0), (0.1, 1.0), (1.0, 0.1), (0.3, 3.0)])
def test_the_odometrys_heading_noise_terms_are_fitted_apart_by_the_loop_edges(kc, kd):
    # the odometry's true heading noise is kc x 0.005 rad/m and kd x 0.02 rad/rad, the
    # model handed in 0.005 and 0.02; 40 loop edges 20-100 steps long, measured to
    # 0.005 rad
    alpha, beta = [], []
    for seed in range(10):
        od, i, j, z, s_dist, s_rot = _heading_noise_case(np.random.default_rng(seed), kc, kd)
        a, b = heading_noise_from_loops(od, i, j, z, s_dist, s_rot, 0.005)
        alpha.append(a)
        beta.append(b)
    # measured over seeds 0-19: the per-radian factor 0.56-1.00 (kd 1, median 0.79-0.89),
    # 2.00-3.55 (kd 3, median 2.82), <= 0.25 (kd 0.1); the per-metre factor is seen
    # less well (its share of a loop's error is small): median 0.50 (kc 1), 0.01 (kc
    # 0.1), 0.38 (kc 1, kd 0.1), 0.13 (kc 0.3), ranges 0.01-2.0. Like every variance
    # fitted to few witnesses, both come out low more often than high
    if kd >= 1:
        assert 0.5 * kd < np.median(beta) < 1.2 * kd
    else:
        # the medians' ratio: 7.5 over the seeds here
        assert max(beta) < 0.3 and np.median(alpha) > 3 * np.median(beta)
    if kc < 1 <= kd:
        assert np.median(alpha) < 0.5 * np.median(beta)


def test_a_wrong_loop_edge_does_not_inflate_the_heading_noise():
    od, i, j, z, s_dist, s_rot = _heading_noise_case(np.random.default_rng(4), 1.0, 1.0)
    z[:3, 2] += 0.5                                 # 3 edges 29 deg off
    without = heading_noise_from_loops(od, i, j, z, s_dist, s_rot, 0.005, removed=range(3))
    assert heading_noise_from_loops(od, i, j, z, s_dist, s_rot, 0.005) == without
    assert max(without) < 2.0
    # all of them left out: nothing to fit
    assert heading_noise_from_loops(od, i, j, z, s_dist, s_rot, 0.005,
                                    removed=range(40)) == (1.0, 1.0)


def _calibration_case(rng, gain, drift, n_edges=40):
    """Odometry (gmapping's noise) on _laps, the same bent by a turn gain and heading
    drift (rad/m), 40 loop edges of 1-3 laps measured to 0.005 rad (z), and the
    per-step heading stds (rad)."""
    truth = _laps(rng)
    od = _noisy_odometry(truth, 0.02, 0.002, 0.02, rng)
    bent = recalibrate_heading(od, gain, drift)
    u = relative(od[:-1], od[1:])
    sth = 0.002 * np.hypot(u[:, 0], u[:, 1]) + 0.02 * np.abs(u[:, 2])
    i = rng.integers(0, 150, n_edges)
    j = i + 80 * rng.integers(1, 4, n_edges) + rng.integers(-2, 3, n_edges)
    z = relative(truth[i], truth[j]) + rng.normal(0.0, 1.0, (n_edges, 3)) * [0.03, 0.03, 0.005]
    return od, bent, i, j, z, sth


@pytest.mark.parametrize('gain, drift, wrong', [(0.03, 0.0, 0), (0.0, 0.004, 0), (0.02, 0.003, 0),
                                                (0.03, 0.0, 3), (0.0, 0.004, 3)])
def test_the_loop_edges_tell_a_calibration_that_bends_the_odometry(gain, drift, wrong):
    # the odometry's headings are right (gmapping's noise only); a calibration fitted
    # to a lost filter bends them by a turn gain and drift: the loop edges (3 of them
    # 0.5 rad off in the last case) prefer the odometry as logged. Turned round (the
    # logged odometry has the bias, the calibration takes it out) they keep the
    # calibration
    for seed in range(10):
        od, bent, i, j, z, sth = _calibration_case(np.random.default_rng(seed), gain, drift)
        z[:wrong, 2] += 0.5
        keep, ll_raw, ll_cal = calibration_by_loops(od, bent, i, j, z, sth, 0.005)
        # measured over seeds 0-19, ll_raw - ll_cal: 18.8-34.4 (gain 0.03), 8.1-25.8
        # (drift 0.004), 20.9-39.3 (both), 17.9-33.5 and 7.6-24.6 with the 3 wrong edges
        # (before they were trimmed under each odometry apart: -2.3-3.8, 2 of 20
        # decided wrong). Not tested: a gain and a drift that cancel on a circuit
        # (-0.02 and 0.004 rad/m at 0.2 rad/m of turn) bend it by nothing to tell
        assert not keep and ll_raw > ll_cal + 5.0
        keep, ll_raw, ll_cal = calibration_by_loops(bent, od, i, j, z, sth, 0.005)
        assert keep and ll_cal > ll_raw + 5.0


def test_the_heading_loglik_is_that_of_the_edges_kept():
    od, bent, i, j, z, sth = _calibration_case(np.random.default_rng(0), 0.0, 0.0)
    keep = np.arange(40) % 2 == 0
    assert loop_heading_loglik(od, i, j, z, sth, 0.005, keep=keep) == pytest.approx(
        loop_heading_loglik(od, i[keep], j[keep], z[keep], sth, 0.005))
    assert loop_heading_loglik(od, i, j, z, sth, 0.005, keep=np.zeros(40, bool)) == 0.0
    # every edge removed: nothing to judge by, the calibration stays
    assert calibration_by_loops(od, bent, i, j, z, sth, 0.005, removed=range(40)) == (True, 0.0, 0.0)


@pytest.mark.parametrize('drift_f', [0.0, 0.01])
def test_the_replay_drops_a_calibration_to_a_lost_filter(drift_f):
    # the corridor loop with fair odometry (1 % scale noise, 0.002 rad/m of drift);
    # the filter's trajectory is the truth with a jitter (2 cm, 0.005 rad) and, in
    # the second case, bent by 0.01 rad/m of heading drift: calibrated to it, the
    # odometry takes 0.008 rad/m of drift from it
    truth, odom, points = _corridor_loop((0.01, 0.005), 0.002)
    rng = np.random.default_rng(0)
    filt = recalibrate_heading(truth, 0.0, drift_f) + rng.normal(0, 1, truth.shape) * [0.02, 0.02, 0.005]
    x, st = close_loops(filt, points, LoopClosureParams(), odometry=odom)
    keep, ll_raw, ll_cal = st['odometry_calibration_by_loops']
    # measured: ll_cal - ll_raw +4.9 (the filter right) and -6.6 (bent); the loop
    # closed to 0.0085 and 0.0101 m (0.0109 keeping the bent calibration). The edges
    # matched again on the solution's layout only: 0.0080 and 0.0082 (0.0109); each
    # as first matched, rematch off: 0.0113 and 0.0120 (0.0133)
    assert keep == (drift_f == 0.0) and abs(ll_cal - ll_raw) > 3.0
    assert _ate(x, truth) < 0.03
    x_off, st_off = close_loops(filt, points, LoopClosureParams(check_calibration=False),
                                odometry=odom)
    assert 'odometry_calibration_by_loops' not in st_off
    if keep:
        np.testing.assert_allclose(x, x_off, atol=1e-9)


def _chain(n, step, sxy, sth):
    """A straight chain of n + 1 poses ``step`` m apart, its edges with stds sxy, sth."""
    x = np.column_stack([np.arange(n + 1) * step, np.zeros(n + 1), np.zeros(n + 1)])
    g = PoseGraph(x)
    for t in range(n):
        g.add(t, t + 1, [step, 0.0, 0.0], np.diag([sxy ** -2, sxy ** -2, sth ** -2]), False)
    return x, g


def test_the_loop_gate_is_the_chains_accumulated_covariance():
    # a chain of 20 edges, 3 cm per axis and (nearly) no heading noise: the pair
    # (0, 20) is uncertain by 20 x (3 cm)^2 per axis, plus the loop edge's own
    n, sxy, own = 20, 0.03, 0.05
    x, g = _chain(n, 0.5, sxy, 1e-6)
    off = np.array([0.2, -0.1, 0.0])
    z = relative(x[0], x[n]) + off
    d2 = loop_mahalanobis(x, g.arrays(), [(0, n)], [z], own, 0.01)
    var = n * sxy ** 2 + own ** 2
    assert d2[0] == pytest.approx((off[0] ** 2 + off[1] ** 2) / var, rel=1e-4)
    # with heading noise the lateral error grows with the lever arms: by Monte Carlo
    sth = 0.01
    x, g = _chain(n, 0.5, sxy, sth)
    rng = np.random.default_rng(3)
    ends = []
    for _ in range(4000):
        p = np.zeros(3)
        for _ in range(n):
            p = compose(p, [0.5 + rng.normal(0, sxy), rng.normal(0, sxy), rng.normal(0, sth)])
        ends.append(p)
    cov = np.cov(np.array(ends).T) + np.diag([own ** 2, own ** 2, 0.01 ** 2])
    off = np.array([0.1, 0.4, 0.02])
    d2 = loop_mahalanobis(x, g.arrays(), [(0, n)], [relative(x[0], x[n]) + off], own, 0.01)
    # measured, rng seeds 0-4: -2.2..+2.7 % off the sampled covariance's (4000 draws;
    # the tolerance is three times that spread)
    assert d2[0] == pytest.approx(float(off @ np.linalg.solve(cov, off)), rel=0.08)


def test_the_loop_gate_passes_a_loose_end_and_stops_where_the_graph_is_sure():
    # 0.5 m off: inside what 60 steps of odometry-like noise allow, far outside what a
    # graph that already holds the pair by a loop edge allows
    n = 60
    x, g = _chain(n, 0.5, 0.03, 0.005)
    z = relative(x[10], x[n]) + [0.0, 0.5, 0.0]
    loose = loop_mahalanobis(x, g.arrays(), [(10, n)], [z], 0.05, 0.01)[0]
    g.add(10, n, relative(x[10], x[n]), np.diag([400.0, 400.0, 1e4]), True)
    sure = loop_mahalanobis(x, g.arrays(), [(10, n)], [z], 0.05, 0.01)[0]
    chi2_99 = LoopClosureParams.weak_chi2
    assert loose < chi2_99 < sure
    assert loop_mahalanobis(x, g.arrays(), [], [], 0.05, 0.01).shape == (0,)


def test_weak_loop_candidates_are_kept_only_through_the_gate():
    # every true match of the corridor loop put in the weak band (min_view_score 0.99):
    # without the band nothing closes; with it the first round defers them (no
    # solution to judge them by), the next admits those the filter's chain allows
    truth, odom, points = _corridor_loop((0.03, 0.01), 0.01)
    strict = dict(min_view_score=0.99, weak_view_score=None)
    x0, st0 = close_loops(odom, points, LoopClosureParams(**strict))
    assert st0['loops'] == 0
    x, st = close_loops(odom, points, LoopClosureParams(**dict(strict, weak_view_score=0.3)))
    # measured (laser seed 1): odometry 0.354 m, after 0.070 m with 7 edges through the
    # gate of 38 tried, none removed (the default, edges above 0.65: 0.053 m, 23 edges;
    # at 0.005 rad/m 22 through the gate, 0.058 m; at 0.015 only 1, 0.340 m: the chain
    # of the filter's steps at sigma_seq_* is sure of more than that drift allows)
    assert st['weak_accepted'] >= 5 and st['loops'] == st['weak_accepted']
    assert st['removed'] == 0
    assert _ate(x, truth) < 0.5 * _ate(odom, truth)
    # a gate that admits nothing (weak_chi2 0): the same as no band
    x1, st1 = close_loops(odom, points, LoopClosureParams(**dict(strict, weak_view_score=0.3,
                                                                  weak_chi2=0.0)))
    assert st1['loops'] == 0 and st1.get('weak_accepted', 0) == 0


def _square_outline(rng, x0, n=240):
    """End points on a 1.5 m square's outline, its corner at (x0, 0)."""
    t = rng.uniform(0.0, 1.5, n)
    side = rng.integers(0, 4, n)
    xy = np.where(side[:, None] == 0, np.stack([t, 0 * t], 1),
         np.where(side[:, None] == 1, np.stack([1.5 + 0 * t, t], 1),
         np.where(side[:, None] == 2, np.stack([t, 1.5 + 0 * t], 1), np.stack([0 * t, t], 1))))
    return xy + [x0, 0.0]


def _cross(rng, x0, n=100):
    """End points on a 0.8 m cross at the centre of the square at (x0, 0)."""
    t = rng.uniform(-0.4, 0.4, n)
    arm = rng.integers(0, 2, n)
    return np.where(arm[:, None] == 0, np.stack([t, 0 * t], 1),
                    np.stack([0 * t, t], 1)) + [x0 + 0.75, 0.75]


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_a_twin_inside_the_fixed_window_loses_to_the_true_place_outside_it(seed):
    # two squares 3.3 m apart, the second with a cross inside; the query is the second
    # seen with a guess that puts it on the first (the filter 3.3 m off, as on aces
    # with twice the converter's drift): the fixed 2 m window holds only the twin,
    # which matches the outline well enough to pass and is not ambiguous in it
    rng = np.random.default_rng(seed)
    shift = 3.3
    target = np.concatenate([_square_outline(rng, 0.0), _square_outline(rng, shift),
                             _cross(rng, shift)])
    target += rng.normal(0.0, 0.01, target.shape)
    query = np.concatenate([_square_outline(rng, shift), _cross(rng, shift)]) - [shift, 0.0]
    query += rng.normal(0.0, 0.01, query.shape)
    lp = LoopClosureParams()
    pose, score, ambiguous, _ = match_correlative(query, target, [0.0, 0.0, 0.0], lp)
    # measured, rng seeds 1-5: at the twin within 1.4 cm, score 0.78-0.83
    assert np.hypot(*pose[:2]) < 0.1 and score > lp.min_score and not ambiguous
    pose, score, ambiguous, _ = match_correlative(query, target, [0.0, 0.0, 0.0], lp,
                                                  window=(4.0, 0.35))
    # measured, rng seeds 1-5: 0.1-3.3 cm and 0-1.2 deg off the true pose, score 0.92-0.97
    assert np.hypot(pose[0] - shift, pose[1]) < 0.05 and abs(pose[2]) < math.radians(2.0)
    assert score > 0.9 and not ambiguous


def test_the_search_window_is_what_the_graph_allows_of_the_pair():
    lp = LoopClosureParams()
    # a straight chain: the pair's covariance is the chain's sum (no heading noise)
    n, sxy = 40, 0.1
    x, g = _chain(n, 0.5, sxy, 1e-6)
    cov = pair_covariance(x, g.arrays(), [(0, 10), (0, n)])
    assert cov[:, 0, 0] == pytest.approx([10 * sxy ** 2, n * sxy ** 2], rel=1e-4)
    # in the frame of an edge error against a z turned by 90 deg, x and y swap
    x, g = _chain(n, 0.5, sxy, 0.01)
    along = pair_covariance(x, g.arrays(), [(0, n)])[0]
    turned = pair_covariance(x, g.arrays(), [(0, n)], [[0.0, 0.0, math.pi / 2]])[0]
    assert along[1, 1] > 2 * along[0, 0]       # the heading lever arms: 0.91 against 0.40
    assert turned[0, 0] == pytest.approx(along[1, 1]) and turned[1, 1] == pytest.approx(along[0, 0])
    w = search_windows(np.array([np.diag([1e-4, 1e-4, 1e-6]),      # sure: the fixed window
                                 np.diag([0.9 ** 2, 0.1, 0.1 ** 2]),  # 3 sigma: 2.7 m, 0.3 rad
                                 np.diag([4.0, 4.0, 1.0])]), lp)      # capped
    assert w[0] == pytest.approx([lp.search_xy, lp.search_theta])
    assert w[1] == pytest.approx([2.7, 0.3])
    assert w[2] == pytest.approx([lp.max_search_xy, lp.max_search_theta])
    # a window that never narrows below the fixed one, even with a smaller cap
    w = search_windows(np.array([np.diag([4.0, 4.0, 1.0])]),
                       dataclasses.replace(lp, max_search_xy=1.0, max_search_theta=0.1))
    assert w[0] == pytest.approx([lp.search_xy, lp.search_theta])


def test_the_loop_search_widens_only_where_the_graph_is_unsure():
    truth, odom, points = _corridor_loop((0.03, 0.01), 0.01)
    # the filter's steps believed to 3 cm: the chain is sure within the fixed window
    _, st = close_loops(odom, points, LoopClosureParams())
    assert st['widened'] == 0 and st['loops'] >= 8
    # believed to 15 cm: every candidate of the first round is searched wider, and the
    # loop still closes on the true edges
    x, st = close_loops(odom, points, LoopClosureParams(sigma_seq_xy=0.15))
    assert st['widened'] > 0 and st['loops'] >= 8
    assert _ate(x, truth) < 0.5 * _ate(odom, truth)
    _, st = close_loops(odom, points, LoopClosureParams(sigma_seq_xy=0.15, window_sigmas=0.0))
    assert st['widened'] == 0


def _walls_seen(angles, walls, max_range=4.0):
    """End points (M, 2, beam order) of beams from the origin at ``angles`` on the
    nearest of the infinite lines ``walls`` ((point, direction) pairs) within reach."""
    out = []
    for a in angles:
        d = np.array([np.cos(a), np.sin(a)])
        best = np.inf
        for p, v in walls:
            p, v = np.asarray(p, float), np.asarray(v, float)
            den = d[0] * -v[1] + d[1] * v[0]
            if abs(den) < 1e-12:
                continue
            r = (p[0] * -v[1] + p[1] * v[0]) / den
            if 0 < r < best:
                best = r
        if best <= max_range:
            out.append(best * d)
    return np.array(out)


def test_a_corridor_scan_informs_across_it_and_not_along_it():
    rng = np.random.default_rng(0)
    angles = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    corridor = [((0.0, 1.0), (1.0, 0.0)), ((0.0, -1.0), (1.0, 0.0))]
    pts = _walls_seen(angles, corridor)
    pts = pts + rng.normal(0.0, 0.002, pts.shape)                 # 2 mm of range noise
    J = scan_normal_information(pts)
    w, v = np.linalg.eigh(J)
    # two straight walls along x: every normal is +-y, so nothing along the corridor
    # (the least eigenvalue with 2 mm of noise, rng seeds 0-4: 0.0030-0.0039; 5 mm 0.014-0.025)
    assert w[1] == pytest.approx(1.0)
    assert w[0] < 0.01 and abs(v[0, 0]) > 0.99
    # the same corridor turned by 30 deg: the information turns with it
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    J30 = scan_normal_information(pts @ np.array([[c, s], [-s, c]]))
    w30, v30 = np.linalg.eigh(J30)
    assert w30[0] < 0.01 and abs(v30[:, 0] @ [c, s]) > 0.99
    # a square room sees both ways alike
    room = [((0.0, 1.5), (1.0, 0.0)), ((0.0, -1.5), (1.0, 0.0)),
            ((1.5, 0.0), (0.0, 1.0)), ((-1.5, 0.0), (0.0, 1.0))]
    assert np.linalg.eigvalsh(scan_normal_information(_walls_seen(angles, room)))[0] > 0.9
    # too few end points, or none with a neighbour near enough: no shape to trust
    assert np.array_equal(scan_normal_information(pts[:4]), np.eye(2))
    assert np.array_equal(scan_normal_information(np.zeros((0, 2))), np.eye(2))
    sparse = np.stack([np.arange(20.0), np.zeros(20)], 1)          # 1 m apart
    assert np.array_equal(scan_normal_information(sparse), np.eye(2))


def test_the_filter_steps_xy_information_follows_its_scan_with_a_floor():
    angles = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    corridor = _walls_seen(angles, [((0.0, 1.0), (1.0, 0.0)), ((0.0, -1.0), (1.0, 0.0))])
    # scan 1 sees a corridor along its own x; the step 0 -> 1 turned by 90 deg, so in
    # pose 0's frame the corridor runs along y
    seq = np.array([[0.5, 0.0, np.pi / 2]])
    shape = _filter_xy_shapes(seq, [corridor, corridor], 0.2)
    w, v = np.linalg.eigh(shape[0])
    assert w == pytest.approx([0.2, 1.0], abs=1e-3)
    assert abs(v[1, 0]) > 0.99                       # the floor along pose 0's y
    assert np.array_equal(_filter_xy_shapes(seq, [corridor, corridor], 1.0)[0], np.eye(2))
    with pytest.raises(ValueError, match='filter_xy_floor'):
        LoopClosureParams(filter_xy_floor=0.0)
