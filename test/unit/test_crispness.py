"""The trajectory's metric scale from the crispness of its scans' end points."""
from types import SimpleNamespace

import numpy as np
import pytest

from progetto_esame.common.world import load_world
from progetto_esame.slam import LaserGeometry, synthetic
from progetto_esame.slam.crispness import crisp_scale, endpoint_cells, scale_trajectory
from progetto_esame.slam.posegraph import LoopClosureParams, scan_points

ANGLES = np.radians(np.arange(-90.0, 90.0, 0.5))    # a 180-degree laser, as the logs'


def _tour(seed, reach=12.0, noise=0.01):
    """True poses every ~0.4 m through the default world's rooms and corridor, and the
    ranges of a laser at base_link's origin seeing to ``reach`` m (``noise`` m)."""
    world = load_world()
    route = [(6.0, 3.6), (9.0, 4.0), (9.0, 10.0), (5.0, 10.0), (5.0, 4.0), (9.0, 4.0)]
    rng = np.random.default_rng(seed)
    poses, ranges, last = [], [], None
    for _, tr, _, _ in synthetic.drive(world, route, dt=0.2, seed=seed):
        if last is None or np.hypot(*(tr[:2] - last[:2])) > 0.4 or abs(tr[2] - last[2]) > 0.4:
            r = world.raycast(tr[0], tr[1], ANGLES + tr[2], reach, height=synthetic.LASER_HEIGHT)
            hit = np.isfinite(r)
            r[hit] += rng.normal(0.0, noise, int(hit.sum()))
            poses.append(tr)
            ranges.append(r)
            last = tr
    return np.array(poses), ranges


def test_a_trajectory_scaled_about_its_start_keeps_its_start_and_headings():
    p = np.array([[1.0, 2.0, 0.3], [2.0, 2.0, 0.5], [2.0, 4.0, -1.0]])
    q = scale_trajectory(p, 1.1)
    assert np.allclose(q[0], p[0]) and np.allclose(q[:, 2], p[:, 2])
    assert np.allclose(q[2, :2], [2.1, 4.2])


def test_end_points_of_one_wall_seen_twice_fall_on_fewer_cells_when_they_agree():
    wall = np.stack([np.full(50, 2.0), np.linspace(-1, 1, 50)], 1)      # 2 m ahead
    same = endpoint_cells(np.array([[0.0, 0, 0], [0.5, 0, 0]]), [wall, wall - (0.5, 0)], 0.05)
    off = endpoint_cells(np.array([[0.0, 0, 0], [0.6, 0, 0]]), [wall, wall - (0.5, 0)], 0.05)
    assert same < off
    assert endpoint_cells(np.zeros((1, 3)), [np.zeros((0, 2))], 0.05) == 0


@pytest.mark.parametrize('wrong', [0.99, 1.0, 1.007])
def test_the_crispest_scale_undoes_a_trajectory_that_is_too_long_or_short(wrong):
    # the true poses of a tour of the four rooms with every step's translation times
    # `wrong`; its scans are the true ones (12 m, 1 cm of noise). Measured over laser
    # seeds 1-4: the scale found times `wrong` is 0.9997-1.0000 in all three cases
    # (counted on one lattice only, 0.9941-0.9969 at 0.05 m: this world's walls lie on
    # cell boundaries)
    for seed in (1, 2):
        poses, ranges = _tour(seed)
        geo = LaserGeometry.from_pose(ANGLES)
        points = [scan_points(r, geo, 0.0, 12.0, 12.0) for r in ranges]
        scale, table = crisp_scale(scale_trajectory(poses, wrong), points, 0.05)
        assert scale * wrong == pytest.approx(1.0, abs=0.001)
        assert table.shape == (17, 2) and table[:, 1].min() < table[0, 1]


def test_no_end_points_give_no_scale():
    scale, table = crisp_scale(np.zeros((3, 3)), [np.zeros((0, 2))] * 3)
    assert scale == 1.0 and (table[:, 1] == 0).all()


def _slam(ranges, max_urange, range_max):
    geo = LaserGeometry.from_pose(ANGLES)
    return SimpleNamespace(geometry=geo, range_min=0.0, range_max=range_max,
                           max_urange=max_urange, history_ranges=ranges,
                           params=SimpleNamespace(delta=0.05))


def test_the_replay_rescales_only_where_the_laser_sees_beyond_max_urange():
    from progetto_esame.nodes.slam_gmapping_replay import rescale_by_crispness
    poses, ranges = _tour(1)
    wrong = scale_trajectory(poses, 1.007)
    st = {}
    out = rescale_by_crispness(_slam(ranges, 6.0, 12.0), wrong, LoopClosureParams(), st)
    assert st['crisp_scale'] * 1.007 == pytest.approx(1.0, abs=0.001)
    assert np.allclose(out, scale_trajectory(wrong, st['crisp_scale']))
    # the filter saw all the laser does (maxUrange at its range): the steps' scale is
    # its own, nothing to add
    for slam, lp in ((_slam(ranges, 11.99, 12.0), LoopClosureParams()),
                     (_slam(ranges, 6.0, 12.0), LoopClosureParams(scale_from_crispness=False))):
        st = {}
        assert rescale_by_crispness(slam, wrong, lp, st) is wrong and 'crisp_scale' not in st
