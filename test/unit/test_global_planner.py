"""The global planner on an occupancy grid: inflation, unknown cost, doorways, no path,
the lookahead point the potential field is pulled to, and the frontier finder."""
import math

import numpy as np
import pytest

from progetto_esame.common.robot_model import load_robot_model
from progetto_esame.planning.global_planner import (
    CostMap,
    GlobalPlanner,
    PlannerParams,
    find_frontiers,
    lookahead_point,
    pad_map,
    path_clearance,
    path_length,
)

RES = 0.05


def room(w=10.0, h=6.0, door=None, wall_x=5.0, value=0):
    """A closed w x h m room of free cells (``value``) with 0.1 m walls; with ``door``
    (y0, y1) a wall at ``wall_x`` with an opening from y0 to y1 (between the faces)."""
    d = np.full((int(round(h / RES)), int(round(w / RES))), value, np.int8)
    d[:2, :] = d[-2:, :] = 100
    d[:, :2] = d[:, -2:] = 100
    if door is not None:
        c = int(round(wall_x / RES))
        for r in range(d.shape[0]):
            y = (r + 0.5) * RES
            if not (door[0] < y < door[1]):
                d[r, c - 1:c + 1] = 100
    return d


def planner(data, **kw):
    gp = GlobalPlanner(PlannerParams(**kw))
    gp.set_map(data, RES, (0.0, 0.0))
    return gp


def test_robot_radius_default_is_the_urdfs():
    assert PlannerParams().robot_radius == pytest.approx(load_robot_model().base_radius)


def test_inflation_is_the_radius_plus_the_margin():
    cm = CostMap(room(), RES, (0.0, 0.0))
    inner = cm.p.robot_radius + cm.p.margin           # 0.245 m from the wall's cells
    # the south wall's cells end at y = 0.1 m: lethal up to ~0.1 + 0.245
    assert cm.state_at(3.0, 0.05) == 'occupied'
    assert cm.state_at(3.0, 0.1 + inner - 0.06) == 'inflated'
    assert cm.state_at(3.0, 0.1 + inner + 0.11) == 'free'


def test_path_keeps_out_of_the_inflation_and_goes_straight_in_the_open():
    gp = planner(room())
    gp.set_goal((8.0, 3.0))
    p = gp.path(2.0, 3.0)
    assert p is not None
    assert path_length(p) == pytest.approx(6.0, abs=0.2)
    assert np.all(np.abs(p[:, 1] - 3.0) < 0.11)


def test_unknown_cells_are_passable_at_a_higher_cost():
    d = room()
    d[20:100, 60:140] = -1                          # an unknown block on the straight line
    gp = planner(d, unknown_cost=2.0)
    gp.set_goal((8.0, 3.0))
    p = gp.path(2.0, 3.0)
    assert p is not None                             # through or around, never refused
    cost = gp.cost_to_goal(2.0, 3.0)
    gp_known = planner(room())
    gp_known.set_goal((8.0, 3.0))
    assert cost > gp_known.cost_to_goal(2.0, 3.0)
    # all unknown: still a path, the straight one
    gp_all = planner(room(value=-1))
    gp_all.set_goal((8.0, 3.0))
    assert path_length(gp_all.path(2.0, 3.0)) == pytest.approx(6.0, abs=0.2)


@pytest.mark.parametrize('width', [0.8, 0.9, 1.0, 1.2])
def test_a_path_goes_through_a_doorway_through_its_middle(width):
    y0 = 3.0 - width / 2
    gp = planner(room(door=(y0, y0 + width)))
    gp.set_goal((8.0, 1.0))
    p = gp.path(1.5, 5.0)
    assert p is not None, width
    at_wall = p[np.argmin(np.abs(p[:, 0] - 5.0))]
    assert abs(at_wall[1] - 3.0) <= 0.1             # the middle, within one planning cell
    c = path_clearance(gp.costmap, p, (1.5, 5.0), 20.0)
    assert c >= gp.p.robot_radius + gp.p.margin


def test_a_doorway_narrower_than_the_robot_has_no_path():
    gp = planner(room(door=(2.8, 3.2)))             # 0.4 m: less than the 0.33 m robot + margins
    gp.set_goal((8.0, 3.0))
    assert gp.path(2.0, 3.0) is None
    assert math.isinf(gp.cost_to_goal(2.0, 3.0))


def test_no_path_into_a_closed_room():
    gp = planner(room(door=(-1.0, -0.5)))            # a full wall at x = 5
    gp.set_goal((8.0, 3.0))
    assert gp.path(2.0, 3.0) is None


def test_blocked_cells_reroute():
    d = room(h=8.0, door=(1.0, 2.0))
    d[int(5.0 / RES):int(6.0 / RES), int(4.9 / RES):int(5.1 / RES)] = 0   # a second door at y 5-6
    gp = planner(d)
    gp.set_goal((8.0, 1.5))
    p = gp.path(2.0, 1.5)
    assert p[np.argmin(np.abs(p[:, 0] - 5.0))][1] < 2.5      # the near door
    gp.block(5.0, 1.5, t=0.0, radius=0.3)
    p = gp.path(2.0, 1.5)
    assert p is not None and p[np.argmin(np.abs(p[:, 0] - 5.0))][1] > 4.5   # the other one
    # the mark survives a new map until blocked_time, then is forgotten
    gp.set_map(d, RES, (0.0, 0.0), t=10.0, path=p)
    assert gp.costmap.blocked.any()
    gp.set_map(d, RES, (0.0, 0.0), t=gp.p.blocked_time + 1.0, path=p)
    assert not gp.costmap.blocked.any()


def test_replans_when_the_map_closes_the_path():
    d = room()
    gp = planner(d)
    gp.set_goal((8.0, 3.0))
    p = gp.path(2.0, 3.0)
    plans = gp.plans
    assert not gp.set_map(d, RES, (0.0, 0.0), t=1.0, path=p)     # same map: no replan
    d2 = d.copy()
    d2[int(2.0 / RES):int(4.0 / RES), int(4.9 / RES):int(5.1 / RES)] = 100  # a wall across it
    assert gp.set_map(d2, RES, (0.0, 0.0), t=2.0, path=p)
    assert gp.plans == plans + 1
    q = gp.path(2.0, 3.0)
    assert q is not None and path_length(q) > path_length(p) + 0.5


def test_a_start_inside_the_inflation_gets_out_to_the_nearest_free_cell():
    gp = planner(room())
    gp.set_goal((8.0, 3.0))
    p = gp.path(3.0, 0.2)                             # 0.1 m from the wall's face
    assert p is not None and not gp.costmap.lethal[gp.costmap.cell(*p[0])]


def test_lookahead_point_along_the_path():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [1.0, 2.0]])
    assert np.allclose(lookahead_point(path, (0.0, 0.0), 0.5), (0.5, 0.0))
    assert np.allclose(lookahead_point(path, (0.0, 0.0), 1.5), (1.0, 0.5))
    # from the point nearest the robot, not from the path's start
    assert np.allclose(lookahead_point(path, (1.1, 0.9), 0.8), (1.0, 1.8))
    assert np.allclose(lookahead_point(path, (0.0, 0.0), 10.0), (1.0, 2.0))   # its end


def test_frontiers_nearest_reachable_first_and_inside_the_bounds():
    d = room(w=10.0, h=6.0, value=-1)
    d[2:-2, 2:60] = 0                                 # known free from the west wall to x = 3
    d[10:40, 120:150] = 0                             # a free island beyond unknown (reachable:
                                                      # unknown is passable)
    cm = CostMap(d, RES, (0.0, 0.0))
    fr = find_frontiers(cm, (1.0, 3.0))
    assert len(fr) == 2
    assert fr[0].point[0] == pytest.approx(2.95, abs=0.11)   # the known area's east edge
    assert all(fr[i].cost <= fr[i + 1].cost for i in range(len(fr) - 1))
    inside = find_frontiers(cm, (1.0, 3.0), bounds=(0.0, 0.0, 2.0, 6.0))
    assert inside == [] or all(f.point[0] <= 2.0 for f in inside)
    # a frontier already visited is left out
    rest = find_frontiers(cm, (1.0, 3.0), exclude=[fr[0].point])
    assert all(math.hypot(f.point[0] - fr[0].point[0], f.point[1] - fr[0].point[1]) >= 0.6
               for f in rest)


def test_no_frontier_in_a_fully_known_room():
    cm = CostMap(room(), RES, (0.0, 0.0))
    assert find_frontiers(cm, (3.0, 3.0)) == []


def test_a_goal_inside_an_obstacle_ends_the_path_at_the_nearest_free_place():
    d = room()
    d[int(2.6 / RES):int(3.4 / RES), int(5.5 / RES):int(6.5 / RES)] = 100   # a 1 x 0.8 m table
    gp = planner(d)
    gp.set_goal((6.0, 3.0))                            # its middle
    p = gp.path(2.0, 3.0)
    assert p is not None
    end = p[-1]
    assert gp.reach_point == (end[0], end[1]) and gp.costmap.state_at(*end) == 'free'
    assert math.hypot(end[0] - 6.0, end[1] - 3.0) < 1.0


def test_pad_map_covers_the_extent_with_unknown_and_keeps_the_coarse_cells_in_place():
    d = room(w=3.0, h=2.0)
    out, origin = pad_map(d, RES, (0.0, 0.0), (-0.33, -0.1, 5.0, 2.0), multiple=2)
    left = int(round(-origin[0] / RES))
    bottom = int(round(-origin[1] / RES))
    assert left % 2 == 0 and bottom % 2 == 0 and left * RES >= 0.33 and bottom * RES >= 0.1
    assert origin[0] + out.shape[1] * RES >= 5.0 and out.shape[0] == d.shape[0] + bottom
    assert np.array_equal(out[bottom:bottom + d.shape[0], left:left + d.shape[1]], d)
    assert (out[:, :left] == -1).all() and (out[:, left + d.shape[1]:] == -1).all()
    same, o2 = pad_map(d, RES, (0.0, 0.0), (0.0, 0.0, 3.0, 2.0), multiple=2)
    assert same is d and o2 == (0.0, 0.0)


def test_a_goal_beyond_the_map_is_planned_to_through_the_unknown_and_the_doorway():
    """The real corridor mission's miss (bench_worlds --real, 2026-12-15): the SLAM map
    covers only what the laser has seen, so the next room's reference point (behind the
    wall) lay off the grid, there was no path, and the field pulled the robot straight
    at the wall for 1,100 s of escapes. The grid now grows to the goal (and to the
    mission's bounds): the path leaves through the doorway."""
    d = room(w=5.1, h=4.0)
    d[int(1.5 / RES):int(2.5 / RES), -2:] = 0         # a doorway to the map's east edge
    gp = GlobalPlanner(PlannerParams())
    gp.set_map(d, RES, (0.0, 0.0))
    goal = (8.0, 3.5)                                  # 2.9 m beyond the map
    gp.set_goal(goal)
    p = gp.path(4.0, 3.4)
    assert p is not None
    assert tuple(p[-1]) == goal
    across = np.nonzero(np.diff(np.sign(p[:, 0] - 5.05)))[0]
    assert len(across) == 1
    assert 1.5 < p[across[0], 1] < 2.5                 # through the doorway, not the wall
    # the mission's bounds as the extent: the grid covers them from the first map
    gp2 = GlobalPlanner(PlannerParams(), extent=(-0.5, -0.5, 14.5, 5.5))
    gp2.set_map(d, RES, (0.0, 0.0))
    cm = gp2.costmap
    assert cm.origin[0] <= -0.5 and cm.origin[0] + cm.shape[1] * cm.resolution >= 14.5
    assert cm.state_at(12.0, 3.0) == 'unknown'
