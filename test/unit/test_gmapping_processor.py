"""gmapping library: the particle filter as a whole, on synthetic drives in the report's world."""
import math
import os

import numpy as np
import pytest
import yaml

from progetto_esame.common.world import load_world
from progetto_esame.evaluation.scoring import map_agreement, pose_error
from progetto_esame.slam import GMappingParams, GridSlamProcessor, LaserGeometry, compose, synthetic
from progetto_esame.slam.synthetic import LASER_ANGLES as ANGLES
from progetto_esame.slam.synthetic import laser_scan

START = np.array([5.5, 1.5, math.pi / 2])


CONFIG = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'gmapping.yaml')


def report_params(**kw):
    """The mission's filter parameters (config/gmapping.yaml, extensions included),
    20 particles unless ``kw`` says otherwise."""
    with open(CONFIG) as f:
        cfg = yaml.safe_load(f)
    p = {k: v for k, v in cfg.items() if k in GMappingParams.names()}
    p['particles'] = 20
    p.update(kw)
    return GMappingParams(**p)


def make_slam(seed=1, **kw):
    slam = GridSlamProcessor(report_params(**kw), seed=seed)
    slam.configure_laser(LaserGeometry.from_pose(ANGLES, 0.1, 0.0, 0.0), 0.15, 4.0)
    return slam


@pytest.fixture(scope='module')
def world():
    return load_world()


def scan(world, pose):
    return laser_scan(world, pose)


def drive(world, waypoints, **kw):
    return synthetic.drive(world, waypoints, start=START, **kw)


ROUTE = [(6.2, 3.4), (8.5, 4.2), (9.0, 5.2), (11.5, 5.4)]   # start room, north, into room 3


def test_first_scan_starts_every_particle_at_the_odometry_pose(world):
    slam = make_slam()
    odom = np.array([5.5, 1.5, 1.0])
    assert slam.process_scan(scan(world, odom), odom, 0.0)
    assert np.allclose(slam.poses, odom)
    assert np.allclose(slam.map_to_odom(), 0)
    one = slam.grids.tiles_in_use()
    assert one > 10
    assert np.all(slam.grids.tables == slam.grids.tables[0])    # one map, shared
    m = slam.occupancy_grid()
    assert set(np.unique(m.data)) == {-1, 0, 100}
    assert m.resolution == 0.05
    # the known area only, on the tiles' lattice from the configured corner (-1, -1)
    tiles = (np.array(m.origin) + 1.0) / (16 * 0.05)
    assert np.allclose(tiles, np.round(tiles)) and np.all(tiles >= 0)
    assert m.data.shape[0] < 16 / 0.05 and m.data.shape[1] < 16 / 0.05


@pytest.mark.parametrize('move, due_after', [((0.1, 0, 0), 5), ((0, 0, 0.1), 5)])
def test_scans_are_integrated_after_linear_or_angular_update(world, move, due_after):
    slam = make_slam()
    odom = START.copy()
    r = scan(world, odom)
    assert slam.process_scan(r, odom, 0.0)
    results = []
    for i in range(1, 7):
        odom = compose(odom, move)
        results.append(slam.process_scan(r, odom, 0.1 * i))
    # 0.5 m / 0.436 rad: the 5th step of 0.1 (m or rad) reaches the threshold
    assert results == [i + 1 == due_after for i in range(6)]
    assert slam.count == 2


def test_temporal_update(world):
    slam = make_slam(temporalUpdate=2.0)
    r = scan(world, START)
    assert slam.process_scan(r, START, 10.0)
    assert not slam.process_scan(r, START, 11.9)
    assert slam.process_scan(r, START, 12.1)
    slam = make_slam()                     # temporalUpdate -1: never
    slam.process_scan(r, START, 10.0)
    assert not slam.process_scan(r, START, 1000.0)


def test_bad_input_is_refused(world):
    slam = make_slam()
    with pytest.raises(ValueError):
        slam.process_scan(np.ones(100), START, 0.0)
    with pytest.raises(ValueError):
        slam.process_scan(scan(world, START), [np.nan, 0, 0], 0.0)
    with pytest.raises(RuntimeError):
        GridSlamProcessor(report_params()).process_scan(np.ones(360), START, 0.0)


def test_minimum_score_keeps_the_odometry_pose(world):
    """Below minimumScore the matched pose is thrown away (the odometry one is kept)."""
    runs = {}
    for ms in (100.0, 1e9):
        slam = make_slam(minimumScore=ms, particles=5, srr=0, srt=0, str=0, stt=0)
        for _, truth, odom, r in drive(world, [(5.5, 2.5)], scale=(0.1, 0.0), dt=0.2):
            if slam.process_scan(r, odom, 0.0):
                at_update = odom
        runs[ms] = (slam.matched_last, slam.best_pose(), at_update, slam.matched_steps())
    matched, pose, odom, steps = runs[1e9]
    assert matched == 0
    assert np.allclose(pose[:2], odom[:2], atol=1e-9)     # no noise, no matching: odometry
    # the trajectory says so: every pose after the first is the motion model's
    assert len(steps) >= 3 and steps[0] and not steps[1:].any()
    matched, pose, odom, steps = runs[100.0]
    assert matched == 5
    assert not np.allclose(pose[:2], odom[:2], atol=0.02)
    assert steps.all()


def test_matched_steps_follow_the_particles_ancestry():
    """matched_steps reads each pose's match flag along the trajectory tree, as
    trajectory() reads the poses: after a resampling a particle's past is its parent's."""
    slam = make_slam(particles=3)
    slam.history_poses = [np.zeros((3, 3))] * 3
    slam.history_stamps = [0.0, 1.0, 2.0]
    slam.history_parents = [np.zeros(3, np.int32), np.array([0, 0, 0], np.int32),
                            np.array([2, 1, 1], np.int32)]
    slam.history_matched = [np.ones(3, bool), np.array([True, False, True]),
                            np.array([False, True, True])]
    # particle 0 at the last scan: unmatched there; its parent at scan 1 was particle 2
    assert slam.matched_steps(0).tolist() == [True, True, False]
    assert slam.matched_steps(1).tolist() == [True, False, True]
    assert slam.matched_steps(2).tolist() == [True, False, True]


def test_motion_noise_is_drawn_at_every_scan_as_gmapping_does(world):
    """gmapping moves every particle with a fresh noise draw at each scan, integrated or
    not (gridslamprocessor.cpp, processScan), so ten 0.1 m steps spread the particles
    by srr * 0.1 m * sqrt(10) along the travel, not srr * 1 m as one draw over the whole
    increment would; the parameters of a yaml tuned for C++ then mean the same here."""
    srr, n, k = 0.1, 800, 10
    slam = make_slam(particles=n, srr=srr, srt=0.0, str=0.0, stt=0.0, linearUpdate=1.0,
                     angularUpdate=10.0, minimumScore=1e9, resampleThreshold=0.0)
    odom = START.copy()
    r = scan(world, odom)
    assert slam.process_scan(r, odom, 0.0)
    step = np.array([0.1, 0.0, 0.0])
    done = [slam.process_scan(r, compose(odom, step * i), 0.1 * i) for i in range(1, k + 1)]
    assert done == [False] * (k - 1) + [True]
    along = (slam.poses[:, 0] - START[0]) * math.cos(START[2]) \
        + (slam.poses[:, 1] - START[1]) * math.sin(START[2])
    want = srr * 0.1 * math.sqrt(k)                 # 3.2 cm; one draw would give 10 cm
    # the sample standard deviation of n draws errs by 1 / sqrt(2 n) = 2.5 % (one sigma):
    # 10 % is four of them, and one draw on the whole increment is 300 % off
    assert np.std(along) == pytest.approx(want, rel=0.10)
    assert np.mean(along) == pytest.approx(0.1 * k, abs=4 * want / math.sqrt(n))
    # best_pose and map_to_odom stay those of the integrated scan between updates
    best = slam.best_pose()
    assert not slam.process_scan(r, compose(odom, step * (k + 1)), 0.1 * (k + 1))
    assert np.array_equal(slam.best_pose(), best)


def test_slam_beats_drifting_odometry_and_maps_the_world(world):
    """Start room to room 3 with odometry 2 % long, turns 4 % wide, 0.03 rad/m drift."""
    slam = make_slam(particles=15, seed=3)
    path = []
    for t, truth, odom, r in drive(world, ROUTE, scale=(0.02, 0.04), drift=0.03, dt=0.2):
        path.append(truth[:2])
        if slam.process_scan(r, odom, t):
            last_truth, last_odom = truth, odom
    assert slam.count > 15
    e_slam, th_slam = pose_error(slam.best_pose(), last_truth)
    e_odom, _ = pose_error(last_odom, last_truth)
    assert e_odom > 0.4
    # 0.13 m and 2 deg: seeds 1-8 end 0.097-0.113 m and 0.8-1.8 deg off with the motion
    # noise drawn at every scan as gmapping does (five scans per update here, so
    # sqrt(5) less noise per update than the former single draw, which gave
    # 0.074-0.114 m); srt/str as C++ gmapping uses them (srt: rotation noise per metre)
    assert e_slam < 0.13 and math.degrees(th_slam) < 2.0
    # map -> odom turns the current odometry pose into the SLAM pose
    assert np.allclose(compose(slam.map_to_odom(), last_odom), slam.best_pose(), atol=1e-9)
    m = slam.occupancy_grid()
    agree = map_agreement(m.data, m.resolution, m.origin, world, path)
    # recall counts every wall surface in view of the true path (evaluation/scoring.py),
    # not only next to known cells as it used to: over filter seeds 1-8 this drive gives
    # precision 0.886-0.894 and recall 0.828-0.847 (0.881-0.914 and 0.832-0.862 with the
    # noise drawn once per update), so 0.85 / 0.80 sit under that spread
    assert agree.precision >= 0.85 and agree.recall >= 0.80, str(agree)
    assert agree.known > 20000


def test_resampling_shares_maps_and_resets_weights(world):
    slam = make_slam(particles=20, resampleThreshold=1.0, ogain=0.01, srr=0.05, srt=0.1,
                     str=0.05, stt=0.1)
    parents = []
    for t, truth, odom, r in drive(world, ROUTE[:1], dt=0.2):
        before = slam.resamples
        if slam.process_scan(r, odom, t) and slam.resamples > before:
            assert np.all(slam.log_weights == 0)
            assert slam.entropy() == pytest.approx(math.log(slam.n))
            # the copies of one parent integrated the scan once and share its tiles
            maps = np.unique(slam.grids.tables.reshape(slam.n, -1), axis=0)
            poses = np.unique(slam.poses, axis=0)
            assert len(maps) == len(poses)
            parents.append(len(poses))
    assert len(parents) >= 2 and min(parents) < 0.75 * slam.n


def test_without_resampling_weights_follow_the_match_likelihood(world):
    slam = make_slam(particles=20, resampleThreshold=0.0, srr=0.05, srt=0.1, str=0.05,
                     stt=0.1)
    for t, truth, odom, r in drive(world, ROUTE[:1], dt=0.2):
        slam.process_scan(r, odom, t)
    assert slam.resamples == 0
    w = slam.weights()
    assert w.sum() == pytest.approx(1.0)
    assert slam.neff < slam.n and slam.entropy() < math.log(slam.n)
    assert slam.best_index() == int(np.argmax(slam.weight_sum))


def test_route_follower_passes_the_waypoints_then_spins():
    route = synthetic.RouteFollower([(1.0, 0.0), (1.0, 1.0)], v=0.5, w_max=1.0, spin=math.pi)
    pose = np.zeros(3)
    reached, dt = [], 0.05
    for _ in range(2000):
        cmd = route.command(*pose)
        if cmd is None:
            break
        if len(route.goals) < 2 and not reached:
            reached.append(pose.copy())
        pose = compose(pose, [cmd[0] * dt, 0.0, cmd[1] * dt])
    assert route.done and route.turned >= math.pi
    assert math.hypot(reached[0][0] - 1.0, reached[0][1]) < 0.1
    assert math.hypot(pose[0] - 1.0, pose[1] - 1.0) < 0.1
    assert route.command(*pose) is None


def test_gmappings_particle_maps_and_the_map_from_the_best_trajectory(world):
    """particle_free_space false (the default, gmapping's way): the particles' maps
    hold end points only, /map is every scan of the best trajectory ray-cast into a
    fresh grid (slam_gmapping's updateMap). The cached map, extended scan by scan,
    equals one rebuilt from nothing at every point of the drive; the drive of
    test_slam_beats_drifting_odometry_and_maps_the_world ends as well mapped. Over
    filter seeds 1-6 (the mission's yaml, 15 particles) it ends 0.094-0.121 m and
    0.5-2.1 deg off, maps of precision 0.880-0.898 and recall 0.809-0.854: the
    bounds below sit under that spread."""
    slam = make_slam(particles=15, seed=1, particle_free_space=False)
    path = []
    checked = 0
    for t, truth, odom, r in drive(world, ROUTE, scale=(0.02, 0.04), drift=0.03, dt=0.2):
        path.append(truth[:2])
        if slam.process_scan(r, odom, t):
            last_truth = truth
            if slam.count % 5 == 0:
                cached = slam.occupancy_grid()
                keep = slam._map_cache
                slam._map_cache = None
                fresh = slam.occupancy_grid()
                assert np.array_equal(cached.data, fresh.data) and cached.origin == fresh.origin
                slam._map_cache = keep
                checked += 1
    assert checked >= 3
    h, v = slam.grids.dense(slam.best_index())
    assert np.array_equal(h, v) and h.sum() > 0          # end points only
    e_slam, th_slam = pose_error(slam.best_pose(), last_truth)
    assert e_slam < 0.13 and math.degrees(th_slam) < 2.5
    m = slam.occupancy_grid()
    assert set(np.unique(m.data)) == {-1, 0, 100}
    agree = map_agreement(m.data, m.resolution, m.origin, world, path)
    assert agree.precision >= 0.87 and agree.recall >= 0.80, str(agree)


def test_release_maps_frees_the_particles_grids_and_keeps_the_results(world):
    """The replay frees the particles' grids before its loop closure: their memory
    goes back (tracemalloc: at least the grids' arrays), the trajectory and the map
    drawn from it are unchanged, and the filter refuses to go on until reset()."""
    import gc
    import tracemalloc
    tracemalloc.start()
    try:
        slam = make_slam(particles=10, seed=2, particle_free_space=False)
        for t, _, odom, r in drive(world, ROUTE[:2], scale=(0.02, 0.04), drift=0.03, dt=0.2):
            slam.process_scan(r, odom, t)
        assert slam.count >= 5
        traj, before = slam.trajectory(), slam.occupancy_grid()
        g = slam.grids
        held = sum(a.nbytes for a in (g.hits, g.visits, g.mean, g.field, g.tables))
        del g
        gc.collect()
        used = tracemalloc.get_traced_memory()[0]
        slam.release_maps()
        gc.collect()
        freed = used - tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    assert freed >= held > 0
    assert np.array_equal(slam.trajectory(), traj)
    after = slam.occupancy_grid()                 # drawn again from the trajectory
    assert np.array_equal(after.data, before.data) and after.origin == before.origin
    with pytest.raises(RuntimeError, match='released'):
        slam.process_scan(scan(world, START), START, 99.0)
    slam.params.particle_free_space = True
    with pytest.raises(RuntimeError, match='released'):
        slam.occupancy_grid()
