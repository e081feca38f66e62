"""gmapping's per-beam match (slam/kernels.py): the compiled loop, the numpy version and
gmapping's definition agree."""
import math
import os

import numpy as np
import pytest

from progetto_esame.slam import GMappingParams, GridSlamProcessor, LaserGeometry, ScanMatcher, TiledGrids
from progetto_esame.slam.kernels import have_numba, match_sums, match_sums_numpy
from progetto_esame.slam.matcher import NULL_LIKELIHOOD
from progetto_esame.slam.processor import FULLNESS_THRESHOLD

DELTA = 0.05


def _room(n_particles=3, seed=0):
    """Particles' hits-only maps of a 4 x 3 m room drawn from noisy poses (walls come out
    one to two cells thick, as on real logs), each particle's map shifted a little."""
    rng = np.random.default_rng(seed)
    g = TiledGrids(n_particles, DELTA, -1, -1, 6, 5)
    t = np.linspace(0, 1, 400)
    walls = np.concatenate([np.stack([4 * t, 0 * t], 1), np.stack([4 * t, 3 + 0 * t], 1),
                            np.stack([0 * t, 3 * t], 1), np.stack([4 + 0 * t, 3 * t], 1),
                            np.stack([1.5 + 0 * t[:100], 1 + t[:100]], 1)])   # a pillar
    for k in range(n_particles):
        for _ in range(3):
            pose = np.array([2.0, 1.5, 0.0]) + rng.normal(0, [0.02, 0.02, 0.005])
            pts = walls + rng.normal(0, 0.01, walls.shape) + [0.03 * k, 0.0]
            local = (pts - pose[:2]) @ np.array([[math.cos(pose[2]), -math.sin(pose[2])],
                                                 [math.sin(pose[2]), math.cos(pose[2])]])
            g.integrate_hits([k], pose[None], local, 1, FULLNESS_THRESHOLD)
    return g


def _scan(pose, n=181):
    """End points (base frame) and beam directions of a scan of the room from ``pose``."""
    ang = np.linspace(-math.pi, math.pi, n, endpoint=False)
    d = np.stack([np.cos(ang + pose[2]), np.sin(ang + pose[2])], 1)
    r = np.full(n, np.inf)
    for wall in ((0, None), (4, None), (None, 0), (None, 3)):
        with np.errstate(divide='ignore', invalid='ignore'):
            if wall[0] is not None:
                s = (wall[0] - pose[0]) / d[:, 0]
            else:
                s = (wall[1] - pose[1]) / d[:, 1]
        r = np.where((s > 0) & (s < r), s, r)
    local = np.stack([np.cos(ang), np.sin(ang)], 1)
    return local * r[:, None], local


def _args(m, g, p, poses, pts, dirs, front):
    win, pc, pu = m._window(np.asarray(p), poses, pts, dirs)
    k = np.arange(len(p))
    centre = g.to_cells(poses[:, 0], poses[:, 1])
    return (np.ascontiguousarray(centre.real - win.x0[k]), np.ascontiguousarray(centre.imag - win.y0[k]),
            np.ascontiguousarray(poses[:, 2]), k, np.ascontiguousarray(pc.real, dtype=float),
            np.ascontiguousarray(pc.imag, dtype=float), np.ascontiguousarray(pu.real),
            np.ascontiguousarray(pu.imag), win.lut, int(win.wt), int(win.W), win.x0, win.y0,
            g.hits.reshape(-1), g.visits.reshape(-1), g.mean.reshape(-1), 1, FULLNESS_THRESHOLD,
            DELTA ** 2 / 0.05, DELTA ** 2 / 0.075, NULL_LIKELIHOOD / 0.075, front)


@pytest.mark.parametrize('front', [False, True])
def test_compiled_loop_equals_the_numpy_version(front):
    """The numba loop the node runs and the vectorised numpy version give the same
    score and log-likelihood, per particle map, with and without the extension's
    free-cell test."""
    assert have_numba(), 'scripts/setup.sh installs python3-numba'
    g = _room()
    m = ScanMatcher(g)
    rng = np.random.default_rng(1)
    poses = np.array([2.0, 1.5, 0.0]) + rng.normal(0, [0.05, 0.05, 0.03], (3, 3))
    pts, dirs = _scan(np.array([2.0, 1.5, 0.0]))
    a = _args(m, g, [0, 1, 2], poses, pts, dirs, front)
    s1, l1 = match_sums()(*a)
    s2, l2 = match_sums_numpy(*a)
    assert np.allclose(s1, s2, rtol=1e-9, atol=1e-9) and np.allclose(l1, l2, rtol=1e-9, atol=1e-9)
    assert front or np.all(s1 > 50)                 # the scan does match the room


def test_score_is_gmappings_closest_mean_hit_point_per_end_point():
    """ScanMatcher.score against gmapping's definition written out cell by cell:
    each end point takes the closest mean hit point among the occupied cells of the
    3 x 3 cells around its own and adds exp(-d^2 / sigma)."""
    g = _room(1)
    m = ScanMatcher(g, exact_score=True)
    pts, dirs = _scan(np.array([2.0, 1.5, 0.0]))
    hits, visits, mean = g.hits.reshape(-1), g.visits.reshape(-1), g.mean.reshape(-1)
    poses = np.array([[2.0, 1.5, 0.0], [2.03, 1.48, 0.01], [1.9, 1.6, -0.02]])
    got = m.score([0], poses[None], pts, dirs)[0]
    for pose, s in zip(poses, got):
        c, sn = math.cos(pose[2]), math.sin(pose[2])
        want = 0.0
        for x, y in pts:
            e = g.to_cells(pose[0] + c * x - sn * y, pose[1] + sn * x + c * y)
            ix, iy = math.floor(e.real), math.floor(e.imag)
            best = math.inf
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    win = g.window([0], np.array([e]), 4.0)
                    f = win.flat(np.zeros(1, np.int64), np.array([iy + dy - win.y0[0]]),
                                 np.array([ix + dx - win.x0[0]]))[0]
                    if hits[f] > 0 and hits[f] > FULLNESS_THRESHOLD * visits[f]:
                        best = min(best, abs(complex(mean[f]) - e) ** 2)
            if best < math.inf:
                want += math.exp(-best * DELTA ** 2 / 0.05)
        assert s == pytest.approx(want, rel=1e-6)


DATA = os.path.join(os.path.dirname(__file__), '..', 'data', 'slam')


def _replay_first40(exact):
    """The port over the first 40 scans of orebro (bag seed 0, test/data/slam) as the
    C++ reference ran them: 1 particle, no motion noise (so the trajectory is the
    climb's alone), the report's update and matching parameters, slam_gmapping's beam
    angles (RangeSensor puts beam i at -n/2 + i increments around the scan's centre:
    half an increment below the scan's own angles) and gmapping's cells (centred on
    multiples of delta: world2map rounds)."""
    p = GMappingParams(particles=1, srr=0.0, srt=0.0, str=0.0, stt=0.0, linearUpdate=0.5,
                       angularUpdate=0.436, minimumScore=100.0, maxUrange=6.0, maxRange=8.0,
                       xmin=-100.0 - DELTA / 2, ymin=-100.0 - DELTA / 2,
                       xmax=100.0 - DELTA / 2, ymax=100.0 - DELTA / 2, exact_score=exact)
    slam = GridSlamProcessor(p, seed=0)
    with open(os.path.join(DATA, 'orebro_first40.scans')) as f:
        head = f.readline().split()
        n, amin, ainc = int(head[1]), float(head[2]), float(head[3])
        slam.configure_laser(LaserGeometry.from_pose(amin + ainc * (np.arange(n) - 0.5)),
                             float(head[4]), float(head[5]))
        for line in f:
            v = line.split()
            slam.process_scan(np.array(v[5:], float), [float(x) for x in v[2:5]], float(v[1]))
    return slam.trajectory()


def test_exact_climb_is_the_released_cpp_matchers_to_a_millimetre():
    """With exact_score, the port's hill climb, map updates and minimumScore fallback
    follow C++ openslam_gmapping (0.2.1 as released, built apart and fed the same
    scans: test/data/slam/orebro_first40_cpp_match.csv) to under a millimetre over
    39 matches of a real log; the default field score parts from it at the first
    match by about a centimetre (over random seeds their medians are level:
    docs/slam.md)."""
    want = np.loadtxt(os.path.join(DATA, 'orebro_first40_cpp_match.csv'), delimiter=',',
                      skiprows=1)
    got = _replay_first40(exact=True)
    assert got.shape == want.shape == (40, 4)
    assert np.abs(got[:, 1:3] - want[:, 1:3]).max() < 1e-3
    assert np.abs(np.angle(np.exp(1j * (got[:, 3] - want[:, 3])))).max() < 1e-4
    field = _replay_first40(exact=False)
    assert np.abs(field[:, 1:3] - want[:, 1:3]).max() > 5e-3
