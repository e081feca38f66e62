"""What the camera has looked at, and where to go to look at the rest (no ROS)."""
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from planner_sim import make_scan  # noqa: E402

from progetto_esame.common.world import parse_world, rasterize  # noqa: E402
from progetto_esame.planning.coverage import ViewCoverage, surface_cells, view_goal  # noqa: E402
from progetto_esame.planning.global_planner import CostMap  # noqa: E402

BOX = parse_world({'bounds': [-0.5, -0.5, 8.5, 4.5], 'start': {'x': 1.0, 'y': 2.0},
                   'walls': [{'segment': s} for s in ([0, 0, 8, 0], [8, 0, 8, 4], [8, 4, 0, 4],
                                                      [0, 4, 0, 0])]})


def costmap(world=BOX, res=0.05):
    b = world.bounds
    shape = (int(round((b[3] - b[1]) / res)), int(round((b[2] - b[0]) / res)))
    occ = rasterize(world, res, (b[0], b[1]), shape)
    data = np.where(occ, 100, 0).astype(np.int8)
    return CostMap(data, res, (b[0], b[1]))


def test_only_what_is_in_front_and_near_is_looked_at():
    cov = ViewCoverage(0.1, view_range=2.5, half_fov=0.6)
    cov.mark((1.0, 2.0, math.pi), make_scan(BOX, (1.0, 2.0, math.pi)))   # facing the west wall
    assert cov.seen(np.array([0.05]), np.array([2.0]))[0]             # 1 m ahead
    assert not cov.seen(np.array([7.95]), np.array([2.0]))[0]          # behind, 7 m
    assert not cov.seen(np.array([1.0]), np.array([3.95]))[0]          # beside (north wall)


def test_view_goal_points_at_the_surface_not_seen_and_none_once_all_is_seen():
    cm = costmap()
    bounds = (0.0, 0.0, 8.0, 4.0)
    rr, cc = surface_cells(cm, bounds)
    assert len(rr) > 100                                              # the four walls' faces
    cov = ViewCoverage(0.1)
    for yaw in np.linspace(-math.pi, math.pi, 24, endpoint=False):     # a spin at (1, 2)
        cov.mark((1.0, 2.0, yaw), make_scan(BOX, (1.0, 2.0, yaw)))
    g = view_goal(cm, cov, (1.0, 2.0), bounds)
    assert g is not None
    assert g.target[0] > 3.0                                          # the far part of the room
    assert 0.8 <= math.hypot(g.point[0] - g.target[0], g.point[1] - g.target[1]) <= 2.0
    for x in np.arange(1.0, 7.6, 0.5):                                 # spins along the room
        for yaw in np.linspace(-math.pi, math.pi, 24, endpoint=False):
            cov.mark((x, 2.0, yaw), make_scan(BOX, (x, 2.0, yaw)))
    assert view_goal(cm, cov, (7.0, 2.0), bounds) is None
