"""gmapping library: the scan matcher finds a known offset on a synthetic map."""
import math

import numpy as np
import pytest

from progetto_esame.common.world import load_world
from progetto_esame.slam import GMappingParams, LaserGeometry, ScanMatcher, TiledGrids, prepare_scan
from progetto_esame.slam.processor import FULLNESS_THRESHOLD

ANGLES = np.linspace(-3.14, 3.14, 360)
GEOM = LaserGeometry.from_pose(ANGLES, 0.1, 0.0, 0.0)
TRUE = np.array([4.6, 1.4, 1.2])           # in the start room, x 2-7, y 0-3


@pytest.fixture(scope='module')
def world():
    return load_world()


def scan(world, pose, noise=0.0, seed=0):
    x, y, t = pose
    r = world.raycast(x + 0.1 * math.cos(t), y + 0.1 * math.sin(t), ANGLES + t, 4.0,
                      height=0.15, min_range=0.15)
    if noise:
        r = r + np.random.default_rng(seed).normal(0, noise, r.shape)
    return prepare_scan(r, GEOM, 0.15, 4.0, 8.0, 6.0, 0.05)


@pytest.fixture(scope='module')
def mapped(world):
    """Particle 0: map of exact scans from three poses; particle 1: the same map 0.2 m east."""
    g = TiledGrids(2, 0.05, -1, -1, 15, 15)
    shift = np.array([0.2, 0.0, 0.0])
    for k, pose in enumerate([TRUE, TRUE + [0.3, 0.2, 0.5], TRUE + [-0.4, 0.3, -0.7]]):
        s = scan(world, pose, noise=0.01, seed=k)
        g.integrate([0], pose[None], s.free_points, s.hit_points, 1, FULLNESS_THRESHOLD)
        g.integrate([1], (pose + shift)[None], s.free_points, s.hit_points, 1,
                    FULLNESS_THRESHOLD)
    return g, shift


@pytest.mark.parametrize('dx, dy, dth_deg', [(0.1, 0.0, 5.0), (-0.1, 0.0, -5.0),
                                             (0.0, 0.1, -5.0), (0.0, -0.1, 5.0),
                                             (0.0707, 0.0707, 5.0), (-0.0707, 0.0707, -5.0)])
def test_matcher_recovers_a_known_offset(world, mapped, dx, dy, dth_deg):
    """From 10 cm and 5 deg off, the hill climbing ends within one cell and 1 deg."""
    g, shift = mapped
    m = ScanMatcher(g)              # gmapping's defaults: sigma 0.05, lstep/astep 0.05, 5 iterations
    s = scan(world, TRUE, noise=0.01, seed=99)
    off = np.array([dx, dy, math.radians(dth_deg)])
    start = np.stack([TRUE + off, TRUE + shift + off])
    best, score = m.optimize([0, 1], start, s.match_points)
    for got, want in zip(best, (TRUE, TRUE + shift)):     # each particle against its own map
        assert math.hypot(*(got[:2] - want[:2])) < 0.05
        assert abs(math.degrees(got[2] - want[2])) < 1.0
    assert np.all(score > 250)      # most of the 360 beams match


def test_score_and_likelihood_peak_at_the_truth(world, mapped):
    g, _ = mapped
    m = ScanMatcher(g)
    s = scan(world, TRUE, noise=0.01, seed=7)
    poses = np.stack([TRUE, TRUE + [0.05, 0, 0], TRUE + [0, 0, 0.03], TRUE + [0.2, 0.1, 0.1]])
    sc, ll = m.score_and_likelihood(np.zeros(4, int), poses, s.match_points)
    assert np.argmax(sc) == 0
    assert ll[0] > ll[1] and ll[0] > ll[2] and ll[0] > ll[3]
    assert np.all(np.diff(sc[[0, 1, 3]]) < 0)
    # a beam with no occupied cell near costs nullLikelihood / lsigma
    far = np.array([[20.0, 20.0, 0.0]])
    _, ll_far = m.score_and_likelihood([0], far, s.match_points)
    assert ll_far[0] == pytest.approx(-0.5 / 0.075 * len(s.match_points), rel=1e-6)
    assert m.score([0], far[None], s.match_points)[0, 0] == 0.0


def test_thick_walls_do_not_cost_the_true_pose_its_likelihood(world):
    """The divergence on real data (orebro, docs/slam.md): a map drawn from poses
    a few cm apart has walls two cells thick; at the true pose every end point still
    has an occupied cell in its kernel and must count as found. The former free-cell
    test (matched cell's neighbour back along the beam occupied -> miss) counted
    nearly two thirds of them (204 of 326) as misses here, so the weights followed noise."""
    g = TiledGrids(1, 0.05, -1, -1, 15, 15)
    rng = np.random.default_rng(3)
    for k in range(12):
        jitter = np.array([*rng.normal(0, 0.03, 2), rng.normal(0, 0.01)])
        s = scan(world, TRUE + jitter, noise=0.01, seed=k)
        g.integrate([0], (TRUE + 2 * jitter)[None], s.free_points, s.hit_points, 1,
                    FULLNESS_THRESHOLD)
    s = scan(world, TRUE, noise=0.01, seed=50)
    m = ScanMatcher(g, fullness=FULLNESS_THRESHOLD)
    poses = np.stack([TRUE, TRUE + [0.15, 0, 0], TRUE + [0, 0, 0.06]])
    _, ll = m.score_and_likelihood([0, 0, 0], poses, s.match_points)
    misses = -ll[0] / (0.5 / 0.075)            # upper bound: a found beam costs < 1 miss
    assert misses < 0.05 * len(s.match_points)
    assert ll[0] > ll[1] and ll[0] > ll[2]
    # the extension free_cell_test is that former behaviour (the mission's yaml has it)
    _, ll_test = ScanMatcher(g, fullness=FULLNESS_THRESHOLD, free_cell_test=True) \
        .score_and_likelihood([0], poses[:1], s.match_points)
    assert -ll_test[0] / (0.5 / 0.075) > 0.3 * len(s.match_points)


def test_matcher_without_beams_keeps_the_pose(mapped):
    g, _ = mapped
    m = ScanMatcher(g)
    start = np.array([[1.0, 2.0, 0.5]])
    best, score = m.optimize([0], start, np.zeros((0, 2)))
    assert np.array_equal(best, start) and score[0] == 0


def test_least_squares_steps_make_the_match_more_precise(world):
    """Along a drive, each scan matched from its true pose against the map of the
    earlier scans (at their true poses): the refined pose stays nearer the truth than
    gmapping's climb alone, which stops anywhere on a plateau about a cell wide."""
    from progetto_esame.slam import synthetic
    route = [(6.2, 3.4), (8.5, 4.2), (9.0, 5.2), (11.5, 5.4)]
    g = TiledGrids(1, 0.05, -1, -1, 15, 15)
    errors = {0: [], 3: []}
    last = None
    for _, truth, _, r in synthetic.drive(world, route, start=(5.5, 1.5, math.pi / 2), seed=1):
        if last is not None and math.hypot(*(truth[:2] - last[:2])) < 0.5 \
                and abs(truth[2] - last[2]) < 0.436:
            continue
        s = prepare_scan(r, GEOM, 0.15, 4.0, 8.0, 6.0, 0.05)
        if last is not None:
            for it in errors:
                pose, _ = ScanMatcher(g, icp_iterations=it).optimize([0], truth[None],
                                                                      s.match_points)
                errors[it].append(math.hypot(*(pose[0, :2] - truth[:2])))
        g.integrate([0], truth[None], s.free_points, s.hit_points, 1, FULLNESS_THRESHOLD)
        last = truth
    plain, refined = np.mean(errors[0]), np.mean(errors[3])
    assert len(errors[3]) > 12
    assert refined < 0.012 and refined < 0.7 * plain, (plain, refined)


def _corridor():
    """Two parallel walls 2 m apart, far longer than the 4 m laser: along x the scan
    says nothing."""
    from progetto_esame.common.world import parse_world
    return parse_world({'bounds': [-12, -2, 12, 4], 'start': {'x': 0, 'y': 1},
                        'walls': [{'segment': [-11, 0, 11, 0]}, {'segment': [-11, 2, 11, 2]}]})


def test_odometry_prior_pulls_along_a_corridor_not_across_it():
    """Along the corridor the walls say nothing (point-to-line residuals alone,
    ``tangential`` 0; the default 0.3 keeps some of the cells' texture): with the
    odometry prior the match stays where the odometry puts it (12 cm down the
    corridor), without it where the climb stopped; across, the walls keep it."""
    w = _corridor()
    truth = np.array([0.0, 1.0, 0.0])
    g = TiledGrids(1, 0.05, -12, -2, 12, 4)
    for k, dx in enumerate([0.0, 0.3, 0.6]):
        p = truth + [dx, 0.0, 0.0]
        s0 = scan(w, p, noise=0.01, seed=1 + k)
        g.integrate([0], p[None], s0.free_points, s0.hit_points, 1, FULLNESS_THRESHOLD)
    prior = truth + [0.12, 0.0, 0.0]
    pts = scan(w, truth, 0.01, 9).match_points
    xs = []
    for std in (0.0, 0.01, 0.005):
        m = ScanMatcher(g, prior_xy=std, prior_theta=0.01, tangential=0.0)
        got, _ = m.optimize([0], (prior + [0.0, 0.04, 0.01])[None], pts, prior=prior[None])
        xs.append(got[0, 0])
        assert abs(got[0, 1] - truth[1]) < 0.025
        assert abs(got[0, 2]) < math.radians(1.0)
    assert abs(xs[1] - prior[0]) < 0.03 and abs(xs[2] - prior[0]) < 0.02
    assert xs[0] < prior[0] - 0.05


@pytest.mark.parametrize('prior_xy', [0.01, GMappingParams().odom_prior_xy])
def test_odometry_prior_is_outweighed_where_the_scan_is_clear(world, mapped, prior_xy):
    g, _ = mapped
    m = ScanMatcher(g, prior_xy=prior_xy, prior_theta=0.01)
    s = scan(world, TRUE, noise=0.01, seed=98)
    prior = TRUE + [0.08, -0.06, math.radians(3.0)]  # a wrong odometry guess
    got, _ = m.optimize([0], prior[None], s.match_points, prior=prior[None])
    assert math.hypot(*(got[0, :2] - TRUE[:2])) < 0.05
    assert abs(math.degrees(got[0, 2] - TRUE[2])) < 1.0


def test_along_a_corridor_a_wrong_draw_stays_and_the_weights_cannot_tell():
    """The seed spread on real logs (orebro, docs/slam.md): gmapping's score only sees
    end points within a cell or so of a mapped wall, so along a corridor nothing pulls
    a particle back. A particle drawn 0.3 m down the corridor (one sigma of the
    default srr 0.1 m/m on orebro's 3 m steps) ends the climb 0.2 m off, and its
    likelihood is within one missed beam (nullLikelihood / lsigma) of the truth's:
    after gmapping's gain 1 / (ogain N), N = 30, their weights differ by under 1 %,
    so resampling keeps either. Across the corridor and in heading the climb
    recovers (0.15 m, 0.1 rad back to within 1 cm, 0.2 deg). Measured: -0.3 m ends at
    -0.23 m, log-likelihood -1.2 against -0.8 at the truth."""
    w = _corridor()
    truth = np.array([0.0, 1.0, 0.0])
    g = TiledGrids(1, 0.05, -12, -2, 12, 4)
    for k, dx in enumerate([-3.0, -1.5, 0.0]):
        p = truth + [dx, 0.0, 0.0]
        g.integrate_hits([0], p[None], scan(w, p, noise=0.01, seed=1 + k).hit_points, 1,
                         FULLNESS_THRESHOLD)
    pts = scan(w, truth, 0.01, 9).match_points
    m = ScanMatcher(g, icp_iterations=0)                   # gmapping's climb alone
    starts = np.array([truth, truth + [-0.3, 0, 0], truth + [0, 0.15, 0], truth + [0, 0, 0.1]])
    got, _ = m.optimize(np.zeros(4, int), starts, pts)
    _, ll = m.score_and_likelihood(np.zeros(4, int), got, pts)
    assert abs(got[1, 0] - truth[0]) > 0.15                # along: stays off
    assert abs(ll[1] - ll[0]) < 0.5 / 0.075
    assert math.exp(-abs(ll[1] - ll[0]) / (3.0 * 30)) > 0.99
    for k in (0, 2, 3):                                    # across, heading: recovers
        assert math.hypot(*(got[k, :2] - truth[:2])) < 0.01
        assert abs(math.degrees(got[k, 2])) < 0.2
