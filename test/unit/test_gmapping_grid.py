"""gmapping library: beam classification, scan integration, copy-on-write tiles, field."""
import math

import numpy as np
import pytest

from progetto_esame.common.world import load_world, rasterize
from progetto_esame.slam import LaserGeometry, TiledGrids, prepare_scan
from progetto_esame.slam import grid as grid_module
from progetto_esame.slam.processor import FULLNESS_THRESHOLD

ANGLES = np.linspace(-3.14, 3.14, 360)
LASER_X = 0.1
GEOM = LaserGeometry.from_pose(ANGLES, LASER_X, 0.0, 0.0)
DELTA = 0.05
BOUNDS = (-1.0, -1.0, 15.0, 15.0)


@pytest.fixture(scope='module')
def world():
    return load_world()


def exact_scan(world, pose):
    x, y, t = pose
    return world.raycast(x + LASER_X * math.cos(t), y + LASER_X * math.sin(t), ANGLES + t,
                         4.0, height=0.15, min_range=0.15)


def prepared(ranges, **kw):
    args = dict(range_min=0.15, range_max=4.0, max_range=8.0, max_urange=6.0, delta=DELTA)
    args.update(kw)
    return prepare_scan(ranges, GEOM, **args)


def integrate(grids, poses, scans, which=None):
    for i, (pose, s) in enumerate(zip(poses, scans)):
        w = [i if which is None else which[i]]
        grids.integrate(w, np.asarray(pose)[None], s.free_points, s.hit_points, 1,
                        FULLNESS_THRESHOLD)


def cell_of(grids, x, y):
    ox, oy = grids.origin
    return int(math.floor((y - oy) / DELTA)), int(math.floor((x - ox) / DELTA))


def test_beam_classification():
    r = np.full(360, 2.0)
    r[0] = np.nan            # erroneous: ignored
    r[1] = np.inf            # no return: free to range_max, no hit
    r[2] = -np.inf           # too close (REP 117): ignored
    r[3] = 0.05              # below range_min: ignored
    r[4] = 4.5               # above range_max: ignored
    s = prepared(r, max_urange=1.5)       # 2.0 m beams are beyond maxUrange: cropped
    assert len(s.hit_points) == 0 and len(s.match_points) == 0
    d = np.hypot(s.free_points[:, 0] - LASER_X, s.free_points[:, 1])
    assert d.max() == pytest.approx(1.45)
    s = prepared(r)
    d = np.hypot(s.free_points[:, 0] - LASER_X, s.free_points[:, 1])
    assert d.max() == pytest.approx(3.95)                    # the inf beam: to 4 m
    assert len(s.hit_points) == 355 and len(s.match_points) == 355
    assert s.n_valid == 355 and s.n_no_return == 1
    assert np.allclose(np.hypot(s.hit_points[:, 0] - LASER_X, s.hit_points[:, 1]), 2.0)
    # maxRange drops beams, lskip thins the matched ones
    r2 = np.full(360, 3.0)
    assert len(prepared(r2, max_range=2.5).hit_points) == 0
    assert len(prepared(r2, lskip=2).match_points) == 120
    # gmapping's behaviour on demand: inf beams clear nothing
    only_inf = np.full(360, np.inf)
    assert len(prepared(only_inf).free_points) > 0
    assert len(prepared(only_inf, clear_no_return=False).free_points) == 0
    with pytest.raises(ValueError):
        prepared(np.ones(10))


def test_free_samples_cover_every_beam_near_its_end():
    """Thinned near the laser, but each beam's last samples are all there."""
    r = np.full(360, 3.0)
    s = prepared(r)
    ang = np.arctan2(s.free_points[:, 1], s.free_points[:, 0] - LASER_X)
    d = np.hypot(s.free_points[:, 0] - LASER_X, s.free_points[:, 1])
    far = d > 2.85
    beams = np.unique(np.round((ang[far] + 3.14) / (6.28 / 359)).astype(int))
    assert len(beams) == 360
    # near the laser a cell is sampled about once, not 360 times
    assert (d < 0.3).sum() < 400                  # 6 samples x 360 beams unthinned


def test_scan_into_empty_map_marks_free_and_occupied_cells(world):
    pose = (5.5, 1.5, math.pi / 2)
    ranges = exact_scan(world, pose)
    g = TiledGrids(1, DELTA, *BOUNDS)
    integrate(g, [pose], [prepared(ranges)])
    hits, visits = g.dense(0)
    truth = rasterize(world, DELTA, g.origin, g.shape, height=0.15)
    near_truth = grid_module_dilate(truth)
    occupied = hits > FULLNESS_THRESHOLD * visits
    free = (visits > 0) & (hits == 0)
    assert occupied.sum() > 100
    assert np.all(near_truth[occupied]), 'an occupied cell is not next to a wall'
    assert not np.any(truth[free] & ~grid_module_dilate(occupied)[free])
    # along every beam that hit: free from the laser to a cell before the end, the end occupied
    lx, ly = pose[0], pose[1] + LASER_X
    for a, r in zip(ANGLES + pose[2], ranges):
        if not np.isfinite(r):
            continue
        for frac in np.arange(0.0, r - 2 * DELTA, DELTA):
            cy, cx = cell_of(g, lx + frac * math.cos(a), ly + frac * math.sin(a))
            assert visits[cy, cx] > 0 and not occupied[cy, cx]
        cy, cx = cell_of(g, lx + r * math.cos(a), ly + r * math.sin(a))
        assert occupied[cy - 1:cy + 2, cx - 1:cx + 2].any()
    # behind the start room's west wall (x = 2) nothing is known
    cy, cx = cell_of(g, 1.5, 1.5)
    assert visits[cy - 3:cy + 4, cx - 3:cx + 4].sum() == 0


def grid_module_dilate(mask):
    from progetto_esame.evaluation.scoring import dilate
    return dilate(mask, 1)


def test_no_return_beams_clear_free_space_to_the_laser_range(world):
    """Facing the open middle of the world, beams see nothing within 4 m."""
    pose = (6.0, 4.5, math.pi / 2)
    ranges = exact_scan(world, pose)
    ahead = np.abs(ANGLES) < 0.2
    assert np.all(np.isinf(ranges[ahead]))
    lx, ly = pose[0], pose[1] + LASER_X
    for clear, expect_free in ((True, True), (False, False)):
        g = TiledGrids(1, DELTA, *BOUNDS)
        integrate(g, [pose], [prepared(ranges, clear_no_return=clear)])
        hits, visits = g.dense(0)
        cy, cx = cell_of(g, lx, ly + 3.9)
        assert (visits[cy, cx] > 0) == expect_free
        assert hits[cy, cx] == 0
        cy, cx = cell_of(g, lx, ly + 4.2)
        assert visits[cy, cx] == 0


def test_copy_on_write_keeps_particles_apart(world):
    pose = np.array([5.5, 1.5, math.pi / 2])
    s = prepared(exact_scan(world, pose))
    g = TiledGrids(3, DELTA, *BOUNDS)
    integrate(g, [pose], [s])                      # particle 0 only
    one_map = g.tiles_in_use()
    g.copy_particles([0, 0, 0])                    # all three share particle 0's tiles
    assert g.tiles_in_use() == one_map
    before = [a.copy() for a in g.dense(0)]
    moved = pose + [0.5, 0.3, 0.2]
    s2 = prepared(exact_scan(world, moved))
    integrate(g, [moved], [s2], which=[2])         # particle 2 writes: it copies what it touches
    after0, after2 = g.dense(0), g.dense(2)
    assert all(np.array_equal(b, a) for b, a in zip(before, after0))
    assert all(np.array_equal(a, b) for a, b in zip(g.dense(0), g.dense(1)))
    assert (after2[1] > before[1]).sum() > 500
    assert one_map < g.tiles_in_use() < 2 * one_map + 20
    g.copy_particles([2, 2, 2])                    # particle 0's own tiles are freed
    assert all(np.array_equal(a, b) for a, b in zip(g.dense(0), after2))
    assert g.tiles_in_use() <= 2 * one_map + 20
    assert g.tiles_in_use() == len(np.unique(g.tables[g.tables > 0]))


def test_field_matches_brute_force(world, monkeypatch):
    """The incrementally refreshed field equals its definition computed from scratch."""
    monkeypatch.setattr(grid_module, '_MEAN_EPS', 0.0)
    rng = np.random.default_rng(5)
    g = TiledGrids(2, DELTA, *BOUNDS)
    base = np.array([5.0, 1.5, 1.0])
    for i in range(6):
        for p in range(2):
            pose = base + rng.normal(0, [0.3, 0.3, 0.5])
            r = exact_scan(world, pose) + rng.normal(0, 0.02, 360)
            s = prepared(r)
            g.integrate([p], pose[None], s.free_points, s.hit_points, 1, FULLNESS_THRESHOLD)
    for p in range(2):
        hits, visits = g.dense(p)
        mean = g.dense_mean(p)
        t = g.tables[p]
        field = g.field[t].transpose(0, 2, 1, 3).reshape(hits.shape)
        occ = (hits > 0) & (hits > FULLNESS_THRESHOLD * visits)
        rows, cols = hits.shape
        cy, cx = np.mgrid[0:rows, 0:cols]
        centre = (cx + g.tx0 * 16 + 0.5) + 1j * (cy + g.ty0 * 16 + 0.5)
        best = np.full(hits.shape, np.inf)
        expect = np.full(hits.shape, grid_module.EMPTY, np.complex64)
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                o = np.roll(np.roll(occ, -dy, 0), -dx, 1)
                m = np.roll(np.roll(mean, -dy, 0), -dx, 1)
                d2 = np.abs(m - centre) ** 2
                better = o & (d2 < best)
                best = np.where(better, d2, best)
                expect = np.where(better, m, expect)
        has = expect != grid_module.EMPTY
        assert has.sum() > 300
        assert np.array_equal(has, field != grid_module.EMPTY)
        assert np.allclose(field[has], expect[has], atol=1e-3)


def test_map_grows_beyond_its_initial_area(world):
    """Like gmapping's map, the grids grow when scans reach past xmin..xmax."""
    g = TiledGrids(1, DELTA, 4.0, 0.0, 6.0, 2.0)          # a 2 x 2 m start area
    pose = (5.5, 1.5, math.pi / 2)
    integrate(g, [pose], [prepared(exact_scan(world, pose))])
    ox, oy = g.origin
    rows, cols = g.shape
    assert ox <= 2.0 and ox + cols * DELTA >= 7.0       # the start room's walls are in
    hits, _ = g.dense(0)
    assert (hits > 0).sum() > 100


def test_known_area_is_the_written_tiles_only(world):
    """/map covers what was seen (grown as the map grows), not the tables' +-100 m:
    the crop holds every visited cell, with the same counts at the same place."""
    pose = (5.5, 1.5, math.pi / 2)
    g = TiledGrids(1, DELTA, -100.0, -100.0, 100.0, 100.0)
    integrate(g, [pose], [prepared(exact_scan(world, pose))])
    hits, visits = g.dense(0)
    kh, kv, (ox, oy) = g.known_dense(0)
    assert visits.shape == (4000, 4000)
    assert kv.shape[0] * kv.shape[1] < 0.002 * visits.size      # a 4 m laser: ~10 x 10 m
    assert kv.sum() == visits.sum() and kh.sum() == hits.sum()
    c0 = int(round((ox - g.origin[0]) / DELTA))
    r0 = int(round((oy - g.origin[1]) / DELTA))
    assert np.array_equal(visits[r0:r0 + kv.shape[0], c0:c0 + kv.shape[1]], kv)
    # a scan farther east grows it
    pose2 = (9.0, 5.0, 0.0)
    integrate(g, [pose2], [prepared(exact_scan(world, pose2))])
    kv2 = g.known_dense(0)[1]
    assert kv2.shape[1] > kv.shape[1] and kv2.sum() == g.dense(0)[1].sum()


def test_hits_only_integration_is_gmappings_particle_map(world):
    """slam_gmapping runs gmapping with generateMap false: a particle's map holds the
    end points only. Every hit cell has hits == visits (occupied however many later
    beams cross it), its mean is the mean of its end points, no other cell is
    visited, and only the tiles holding end points are allocated (the free-space
    integration of the same scan writes every tile its beams cross)."""
    pose = np.array([4.6, 1.4, 1.2])
    s = prepared(exact_scan(world, pose))
    hits_only = TiledGrids(1, DELTA, *BOUNDS)
    hits_only.integrate_hits([0], pose[None], s.hit_points, 1, FULLNESS_THRESHOLD)
    full = TiledGrids(1, DELTA, *BOUNDS)
    integrate(full, [pose], [s])
    h, v = hits_only.dense(0)
    assert h.sum() == len(s.hit_points) and np.array_equal(h > 0, v > 0)
    assert np.array_equal(h, v)
    assert hits_only.tiles_in_use() < 0.6 * full.tiles_in_use()
    # a second scan from elsewhere: its beams cross the first scan's cells, which stay hit
    pose2 = np.array([3.0, 2.0, -0.4])
    s2 = prepared(exact_scan(world, pose2))
    hits_only.integrate_hits([0], pose2[None], s2.hit_points, 1, FULLNESS_THRESHOLD)
    h2, v2 = hits_only.dense(0)
    assert np.all(h2[h > 0] >= h[h > 0]) and np.array_equal(h2, v2)
    # each cell's mean hit point is the mean of its end points: summed over the cells,
    # mean * hits is the sum of all the end points (grid cells from the anchor)
    ends = []
    for p, sc in ((pose, s), (pose2, s2)):
        c, sn = math.cos(p[2]), math.sin(p[2])
        ends.append(p[:2] + sc.hit_points @ np.array([[c, sn], [-sn, c]]))
    ends = (np.vstack(ends) - hits_only.anchor) / DELTA
    total = (hits_only.dense_mean(0) * h2).sum()
    assert abs(total.real - ends[:, 0].sum()) < 1e-3 * len(ends)
    assert abs(total.imag - ends[:, 1].sum()) < 1e-3 * len(ends)


def _field_misses(hits_only):
    """Cells whose field differs from a full recomputation by more than _MEAN_EPS,
    after six jittered scans integrated one way or the other, and the cells with a field."""
    g = TiledGrids(1, DELTA, *BOUNDS)
    rng = np.random.default_rng(4)
    for k in range(6):
        pose = np.array([4.6, 1.4, 1.2]) + [*rng.normal(0, 0.05, 2), rng.normal(0, 0.02)]
        s = prepared(exact_scan(load_world(), pose) + rng.normal(0, 0.01, 360))
        if hits_only:
            g.integrate_hits([0], pose[None], s.hit_points, 1, FULLNESS_THRESHOLD)
        else:
            g.integrate([0], pose[None], s.free_points, s.hit_points, 1, FULLNESS_THRESHOLD)
    t = g.tables[0]
    before = g.field[t].copy()
    rows, cols = np.divmod(np.flatnonzero(t.reshape(-1)), t.shape[1])
    win = g.window(np.array([0]), g.to_cells(np.array([7.0]), np.array([7.0])), 200.0)
    yy, xx = np.meshgrid(np.arange(16), np.arange(16), indexing='ij')
    cy = (((rows + g.ty0 - win.ty0[0]) * 16)[:, None, None] + yy).reshape(-1)
    cx = (((cols + g.tx0 - win.tx0[0]) * 16)[:, None, None] + xx).reshape(-1)
    g.refresh_field(win, np.zeros(len(cy), np.int64), cy, cx, 1, FULLNESS_THRESHOLD,
                    around=False)
    after = g.field[t]
    assert np.array_equal(before == grid_module.EMPTY, after == grid_module.EMPTY)
    return int((np.abs(before - after) > grid_module._MEAN_EPS).sum()), \
        int((after != grid_module.EMPTY).sum())


def test_hits_only_field_is_kept_as_well_as_the_free_space_integration_keeps_it():
    """The matcher's field after hits-only integration (sparse, incremental offers)
    against a full recomputation: the same cells have a field, and the cells whose
    field point is off by more than _MEAN_EPS are no more than with the free-space
    integration of the same scans (measured: 13 of 1148 both ways, the incremental
    refresh's approximation)."""
    miss_h, n_h = _field_misses(True)
    miss_f, n_f = _field_misses(False)
    assert n_h == n_f and miss_h <= miss_f and miss_h < 0.02 * n_h
