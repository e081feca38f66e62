"""Evaluation helpers: map agreement with the true world, pose and trajectory errors."""
import math

import numpy as np
import pytest

from progetto_esame.common.robot_model import load_robot_model
from progetto_esame.common.world import load_world, rasterize
from progetto_esame.evaluation.scoring import (
    dilate,
    interpolate_poses,
    laser_height,
    map_agreement,
    pose_error,
    relative_pose_error,
    room_coverage,
    trajectory_errors,
    truth_grid,
    visible_surface,
)

RES = 0.05
ORIGIN = (-1.0, -1.0)
SHAPE = (320, 320)


@pytest.fixture(scope='module')
def world():
    return load_world()


@pytest.fixture(scope='module')
def truth(world):
    return truth_grid(world, RES, ORIGIN, SHAPE)


def cells(x0, x1, y0, y1):
    """Index slices of the world rectangle [x0, x1] x [y0, y1]."""
    c0, c1 = int((x0 - ORIGIN[0]) / RES), int((x1 - ORIGIN[0]) / RES)
    r0, r1 = int((y0 - ORIGIN[1]) / RES), int((y1 - ORIGIN[1]) / RES)
    return slice(r0, r1), slice(c0, c1)


def map_of(truth, area):
    """The perfect map of ``area``: true walls occupied, the rest free, unknown outside."""
    data = np.full(truth.shape, -1, np.int8)
    data[area] = np.where(truth[area], 100, 0)
    return data


def test_dilate_is_a_chebyshev_ball():
    m = np.zeros((7, 7), bool)
    m[3, 3] = True
    assert dilate(m, 1).sum() == 9 and dilate(m, 2).sum() == 25
    assert np.array_equal(dilate(m, 0), m)
    m[0, 0] = True                       # borders do not wrap
    assert not dilate(m, 1)[6, 6]


def test_truth_at_the_laser_height(world, truth):
    r, c = cells(1.9, 2.1, 1.0, 1.2)     # start room west wall
    assert truth[r, c].any()
    box5 = world.obstacles[4]            # the stacked box, 0.3-0.6 m: above the laser plane
    assert box5.z > laser_height()
    everything = rasterize(world, RES, ORIGIN, SHAPE, height=None)
    assert everything.sum() > truth.sum()


def test_laser_height_is_the_urdf_chain():
    model = load_robot_model()
    assert laser_height() == pytest.approx(model.mount('laser')[2])   # base_link on the floor
    assert model.height('base_link') == 0.0
    with pytest.raises(KeyError):
        model.height('no_such_link')


START_ROOM_PATH = [(3.0, 1.0), (6.5, 1.0), (6.5, 2.5), (3.0, 2.5)]   # inside it, all free


def test_perfect_map_of_the_start_room(world, truth):
    area = cells(2.05, 6.95, 0.05, 2.95)           # inside the start room, all free
    data = np.full(truth.shape, -1, np.int8)
    data[area] = np.where(truth[area], -1, 0)
    a = map_agreement(data, RES, ORIGIN, world, START_ROOM_PATH, truth=truth)
    # the walls were in view from the path, but the map has none: all missed
    assert a.occupied == 0 and a.precision == 1.0
    assert a.surface > 200 and a.recall == 0.0
    # mapping the room's wall faces too gives a perfect precision; recall counts what
    # the laser saw through the open north side as well, which this map left out
    area = cells(1.95, 7.05, -0.05, 3.05)
    data = map_of(truth, area)
    a = map_agreement(data, RES, ORIGIN, world, START_ROOM_PATH, truth=truth)
    assert a.precision == 1.0 and 0.5 < a.recall < 0.95
    assert a.known == data[area].size
    # the whole world mapped perfectly: recall 1 over what the path saw
    a = map_agreement(map_of(truth, cells(-0.5, 14.5, -0.5, 14.5)), RES, ORIGIN, world,
                      START_ROOM_PATH, truth=truth)
    assert a.precision == 1.0 and a.recall == 1.0


def test_a_one_room_map_no_longer_scores_full_recall(world, truth):
    """Recall counts the surface in view of the path (or all of it), not only where the
    map is known: a map of the start room alone misses the other rooms' walls."""
    data = map_of(truth, cells(1.95, 7.05, -0.05, 3.05))
    a = map_agreement(data, RES, ORIGIN, world, truth=truth)        # no path: every wall
    assert a.precision == 1.0 and a.recall < 0.25
    tour = [(5.5, 1.5), (6.0, 4.5), (3.0, 8.0), (6.0, 8.0), (7.0, 12.0), (7.0, 8.0),
            (11.0, 6.0), (6.0, 4.5), (5.5, 1.5)]
    seen_all = visible_surface(world, RES, ORIGIN, SHAPE, tour)
    seen_start = visible_surface(world, RES, ORIGIN, SHAPE, START_ROOM_PATH)
    assert seen_start.sum() < seen_all.sum()
    a = map_agreement(data, RES, ORIGIN, world, tour, truth=truth, visible=seen_all)
    assert a.recall < 0.4


def test_visible_surface_stops_at_the_walls_and_the_range(world):
    # from inside room 2 nothing of room 3's east wall (x = 14) is in view
    seen = visible_surface(world, RES, ORIGIN, SHAPE, [(7.0, 12.5)])
    r, c = cells(13.9, 14.1, 3.0, 11.0)
    assert not seen[r, c].any()
    assert seen[cells(6.0, 8.0, 13.9, 14.1)].any()                 # its north wall is
    short = visible_surface(world, RES, ORIGIN, SHAPE, [(7.0, 12.5)], max_range=1.6)
    assert 0 < short.sum() < seen.sum()


def test_room_coverage(world, truth):
    room2 = world.room('room2')
    full = map_of(truth, cells(-0.5, 14.5, -0.5, 14.5))
    assert room_coverage(full, RES, ORIGIN, world, room2, truth=truth) == pytest.approx(1.0)
    half = full.copy()
    xmin, ymin, xmax, ymax = room2.bounds
    half[cells(xmin, 0.5 * (xmin + xmax), ymin, ymax)] = -1
    cov = room_coverage(half, RES, ORIGIN, world, room2, truth=truth)
    assert 0.4 < cov < 0.6
    empty = np.full(SHAPE, -1, np.int8)
    assert room_coverage(empty, RES, ORIGIN, world, room2, truth=truth) == 0.0


def test_shifted_map_loses_precision_and_recall(world, truth):
    area = cells(1.95, 7.05, -0.05, 3.05)
    good = map_of(truth, area)
    for shift, expect_ok in ((1, True), (3, False)):
        data = np.roll(good, shift, axis=1)
        a = map_agreement(data, RES, ORIGIN, world, START_ROOM_PATH, truth=truth,
                          max_range=1.5)
        ok = a.precision >= 0.85 and a.recall >= 0.85
        assert ok == expect_ok, (shift, str(a))


def test_spurious_cells_cost_precision_only(world, truth):
    area = cells(1.95, 7.05, -0.05, 3.05)
    data = map_of(truth, area)
    base = map_agreement(data, RES, ORIGIN, world, START_ROOM_PATH, truth=truth)
    r, c = cells(3.0, 4.0, 1.0, 2.0)          # a 20 x 20 cell phantom in the free room
    data[r, c] = 100
    a = map_agreement(data, RES, ORIGIN, world, START_ROOM_PATH, truth=truth)
    assert a.occupied == base.occupied + 400
    assert a.precision == pytest.approx(base.occupied / (base.occupied + 400))
    assert a.recall == base.recall


def test_empty_map(world):
    a = map_agreement(np.full(SHAPE, -1, np.int8), RES, ORIGIN, world)
    assert (a.precision, a.recall, a.occupied, a.known) == (1.0, 0.0, 0, 0)
    assert a.surface > 1000                     # every wall is still there to be found
    with pytest.raises(ValueError):
        map_agreement(np.zeros(10), RES, ORIGIN, world)


def test_pose_error_wraps_the_heading():
    d, th = pose_error([1.0, 1.0, math.pi - 0.01], [1.3, 1.4, -math.pi + 0.01])
    assert d == pytest.approx(0.5) and th == pytest.approx(0.02)


def test_interpolation_and_trajectory_errors():
    t = np.array([0.0, 1.0, 2.0])
    true = np.array([[0.0, 0.0, 3.0], [1.0, 0.0, -3.0], [2.0, 0.0, -2.0]])
    mid = interpolate_poses([0.5, 5.0], t, true)
    assert mid[0, 0] == pytest.approx(0.5)
    # from 3.0 to -3.0 the short way round passes pi, not 0
    assert abs(mid[0, 2]) == pytest.approx(math.pi, abs=0.3)
    assert np.allclose(mid[1], true[-1])
    est = true + [0.1, 0.0, 0.0]
    d, th = trajectory_errors([0.0, 1.0, 3.0], est[[0, 1, 2]], t, true)
    assert len(d) == 2                        # t = 3 is past the truth
    assert np.allclose(d, 0.1) and np.allclose(th, 0.0)
    with pytest.raises(ValueError):
        interpolate_poses([0.0], [1.0, 0.0], true[:2])


def _walk(steps, start=(0.0, 0.0, 0.0)):
    """Poses (N + 1, 3) composed from increments (N, 3) in the body frame."""
    out = [np.asarray(start, float)]
    for dx, dy, dth in steps:
        x, y, th = out[-1]
        out.append(np.array([x + math.cos(th) * dx - math.sin(th) * dy,
                             y + math.sin(th) * dx + math.cos(th) * dy, th + dth]))
    return np.array(out)


def test_relative_pose_error_ignores_a_rigid_transform():
    rng = np.random.default_rng(3)
    ref = _walk(np.column_stack([rng.uniform(0.3, 0.6, 40), np.zeros(40), rng.normal(0, 0.3, 40)]))
    c, s = math.cos(0.7), math.sin(0.7)
    moved = np.column_stack([ref[:, 0] * c - ref[:, 1] * s + 5.0, ref[:, 0] * s + ref[:, 1] * c - 2.0,
                             ref[:, 2] + 0.7])
    for lag in (1, 5):
        d, th = relative_pose_error(moved, ref, lag)
        assert len(d) == len(ref) - lag
        assert np.allclose(d, 0.0, atol=1e-9) and np.allclose(th, 0.0, atol=1e-9)


def test_relative_pose_error_tells_a_drift_from_a_jitter():
    # a 1 deg error on every step accumulates with the lag; a 1 deg jitter about the
    # true poses does not (what the filter/odometry comparison of docs/slam.md reads)
    steps = np.tile([0.5, 0.0, 0.0], (60, 1))
    ref = _walk(steps)
    drift = _walk(steps + [0.0, 0.0, math.radians(1.0)])
    jitter = ref + np.column_stack([np.zeros((61, 2)),
                                    math.radians(1.0) * (-1.0) ** np.arange(61)])
    _, th_d1 = relative_pose_error(drift, ref, 1)
    _, th_d16 = relative_pose_error(drift, ref, 16)
    _, th_j1 = relative_pose_error(jitter, ref, 1)
    _, th_j16 = relative_pose_error(jitter, ref, 16)
    assert np.allclose(np.degrees(th_d1), 1.0) and np.allclose(np.degrees(th_d16), 16.0)
    assert np.allclose(np.degrees(th_j1), 2.0) and np.allclose(np.degrees(th_j16), 0.0, atol=1e-9)
    d16, _ = relative_pose_error(drift, ref, 16)
    assert np.all(d16 > 0.05)                 # a turned path ends elsewhere


def test_relative_pose_error_bad_input():
    with pytest.raises(ValueError):
        relative_pose_error(np.zeros((3, 3)), np.zeros((4, 3)))
    with pytest.raises(ValueError):
        relative_pose_error(np.zeros((3, 3)), np.zeros((3, 3)), lag=0)
    d, th = relative_pose_error(np.zeros((2, 3)), np.zeros((2, 3)), lag=5)
    assert len(d) == 0 and len(th) == 0
