"""Evaluation helpers: map agreement with the true world, pose and trajectory errors."""
import math

import numpy as np
import pytest

from progetto_esame.common.world import load_world
from progetto_esame.evaluation.scoring import (
    dilate,
    interpolate_poses,
    map_agreement,
    pose_error,
    trajectory_errors,
    truth_grid,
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
    assert box5.z > 0.1505
    everything = truth_grid(world, RES, ORIGIN, SHAPE, height=None)
    assert everything.sum() > truth.sum()


def test_perfect_map_of_the_start_room(world, truth):
    area = cells(2.05, 6.95, 0.05, 2.95)           # inside the start room, all free
    data = np.full(truth.shape, -1, np.int8)
    data[area] = np.where(truth[area], -1, 0)
    a = map_agreement(data, RES, ORIGIN, world, truth=truth)
    # the walls are in the one-cell rim of the area seen, but the map has none: all missed
    assert a.occupied == 0 and a.precision == 1.0
    assert a.surface > 200 and a.recall == 0.0
    # mapping the room's wall faces too gives a perfect score
    area = cells(1.95, 7.05, -0.05, 3.05)
    data = map_of(truth, area)
    a = map_agreement(data, RES, ORIGIN, world, truth=truth)
    assert a.precision == 1.0 and a.recall == 1.0
    assert a.surface > 200 and a.occupied > 200
    assert a.known == data[area].size and a.seen > a.known


def test_shifted_map_loses_precision_and_recall(world, truth):
    area = cells(1.95, 7.05, -0.05, 3.05)
    good = map_of(truth, area)
    for shift, expect_ok in ((1, True), (3, False)):
        data = np.roll(good, shift, axis=1)
        a = map_agreement(data, RES, ORIGIN, world, truth=truth)
        ok = a.precision >= 0.85 and a.recall >= 0.85
        assert ok == expect_ok, (shift, str(a))


def test_spurious_cells_cost_precision_only(world, truth):
    area = cells(1.95, 7.05, -0.05, 3.05)
    data = map_of(truth, area)
    base = map_agreement(data, RES, ORIGIN, world, truth=truth)
    r, c = cells(3.0, 4.0, 1.0, 2.0)          # a 20 x 20 cell phantom in the free room
    data[r, c] = 100
    a = map_agreement(data, RES, ORIGIN, world, truth=truth)
    assert a.occupied == base.occupied + 400
    assert a.precision == pytest.approx(base.occupied / (base.occupied + 400))
    assert a.recall == base.recall


def test_empty_map(world):
    a = map_agreement(np.full(SHAPE, -1, np.int8), RES, ORIGIN, world)
    assert (a.precision, a.recall, a.occupied, a.surface, a.known) == (1.0, 1.0, 0, 0, 0)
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
