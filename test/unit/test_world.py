"""World file loading, validation and ground-truth rasterisation."""
import math

import numpy as np
import pytest
import yaml

from progetto_esame.common.world import Box, WorldFileError, load_world, parse_world, rasterize


@pytest.fixture(scope='module')
def world():
    return load_world()


def minimal(**extra):
    d = {'bounds': [0, 0, 4, 4], 'start': {'x': 1, 'y': 1}, 'walls': []}
    d.update(extra)
    return d


def test_report_world_numbers(world):
    assert world.start == pytest.approx((5.5, 1.5, math.pi / 2), abs=1e-6)
    refs = {r.name: r.reference for r in world.rooms}
    assert refs == {'start_room': (5.5, 1.5), 'room1': (3, 8), 'room2': (7, 11), 'room3': (11, 6)}
    markers = {m.id: (m.x, m.y, m.height) for m in world.markers}
    assert markers == {'id1': (0.05, 5.5, 0.3), 'id2': (9.9, 12.3, 0.3), 'id3': (10.05, 3.7, 0.3)}
    # every marker is inside its room and faces into it
    for m, room in (('id1', 'room1'), ('id2', 'room2'), ('id3', 'room3')):
        mk = world.marker(m)
        assert world.room(room).contains(mk.x + 0.3 * math.cos(mk.facing),
                                         mk.y + 0.3 * math.sin(mk.facing))
    xs = [c for w in world.walls for c in w.corners()[:, 0]]
    ys = [c for w in world.walls for c in w.corners()[:, 1]]
    assert max(xs) - min(xs) == pytest.approx(14.1) and max(ys) - min(ys) == pytest.approx(14.1)


def test_markers_need_an_exploration_cycle(world):
    """The report's placement: from a room's reference point no marker is in plain sight
    within 3 m and 45 deg off its normal (the envelope the detector is held to), so the
    report's detector needed at least one exploration cycle. This one decodes further
    head-on (to ~4 m), so id1 and id2 are often read during the first spin (README)."""
    for m, room in (('id1', 'room1'), ('id2', 'room2'), ('id3', 'room3')):
        mk, ref = world.marker(m), world.room(room).reference
        dist = math.hypot(mk.x - ref[0], mk.y - ref[1])
        ang = math.atan2(mk.y - ref[1], mk.x - ref[0])
        blocked = world.raycast(ref[0], ref[1], [ang], dist - 0.1)[0] < dist - 0.1
        off_normal = abs(math.remainder(ang + math.pi - mk.facing, 2 * math.pi))
        assert blocked or dist > 3.0 or off_normal > math.radians(45), (m, dist, off_normal)


def test_wall_lands_in_the_right_cells():
    w = parse_world(minimal(walls=[{'segment': [1.0, 2.0, 3.0, 2.0], 'thickness': 0.1}]))
    g = rasterize(w, 0.1, (0.0, 0.0), (40, 40))
    # the wall covers y in [1.95, 2.05]: rows 19 (1.9-2.0) and 20 (2.0-2.1); x in [1, 3]
    rows, cols = np.nonzero(g)
    assert set(rows) == {19, 20}
    assert cols.min() == 10 and cols.max() == 29   # cells only touching x = 1 or 3 stay free
    assert g[19, 10:30].all() and g[20, 10:30].all()
    assert not g[18].any() and not g[21].any()


def test_rotated_box_and_cylinder_cells():
    w = parse_world(minimal(obstacles=[
        {'type': 'box', 'centre': [2, 2], 'size': [1.0, 0.2, 1], 'yaw': math.pi / 4},
        {'type': 'cylinder', 'centre': [0.5, 3.5], 'radius': 0.25, 'height': 1}]))
    res = 0.02
    g = rasterize(w, res, (0, 0), (200, 200))
    # cells on the box's diagonal are occupied, cells on the other diagonal are not
    for t in np.linspace(-0.45, 0.45, 10):
        x, y = 2 + t * math.cos(math.pi / 4), 2 + t * math.sin(math.pi / 4)
        assert g[int(y / res), int(x / res)]
    assert not g[int((2 + 0.3) / res), int((2 - 0.3) / res)]
    # the cylinder's area matches pi r^2 within the boundary cells
    r0, r1, c0, c1 = int(3.1 / res), int(3.9 / res), 0, int(0.9 / res)
    area = g[r0:r1, c0:c1].sum() * res * res
    assert math.pi * 0.25 ** 2 < area < math.pi * (0.25 + 1.5 * res) ** 2


def test_height_filter():
    w = parse_world(minimal(obstacles=[{'type': 'box', 'centre': [2, 2], 'size': [1, 1, 0.3], 'z': 0.3}]))
    assert rasterize(w, 0.1, (0, 0), (40, 40), height=0.15).sum() == 0
    assert rasterize(w, 0.1, (0, 0), (40, 40), height=0.45).sum() > 0


def test_raycast_exact_distances(world):
    d = world.raycast(5.5, 1.5, [0, math.pi / 2, math.pi, -math.pi / 2], 4.0)
    # east wall face x = 6.95, box 1 face y = 4.1, west wall face 2.05, south face 0.05
    assert d == pytest.approx([1.45, 2.6, 3.45, 1.45])
    far = world.raycast(5.5, 1.5, [math.pi / 2], 2.0)
    assert np.isinf(far[0])


@pytest.mark.parametrize('data, problem', [
    ([], 'top level'),
    ({'start': {'x': 0, 'y': 0}, 'walls': []}, "missing required key 'bounds'"),
    (dict(minimal(), walls=[{'segment': [0, 0, 1]}]), 'walls[0].segment'),
    (dict(minimal(), walls=[{'segment': [0, 0, 0, 0]}]), 'zero length'),
    (dict(minimal(), obstacles=[{'type': 'cone', 'centre': [1, 1]}]), 'box or cylinder'),
    (dict(minimal(), obstacles=[{'type': 'box', 'centre': [1, 1], 'size': [1, -1, 1]}]), 'size y'),
    (dict(minimal(), start={'x': 'a', 'y': 0}), 'start.x'),
    (dict(minimal(), start={'x': 9, 'y': 0}), 'outside'),
    (dict(minimal(), bounds=[0, 0, float('nan'), 1]), 'finite'),
    (dict(minimal(), rooms=[{'name': 'r', 'reference': [1, 1], 'bounds': [0, 0, 2, 2],
                             'doors': [[1, 'x']]}]), 'rooms[0].doors[0][1]'),
    (dict(minimal(), rooms=[{'name': 'r', 'reference': [1, 1], 'bounds': [0, 0, 2, 2],
                             'doors': [[99, 1]]}]), 'door [99.0, 1.0] is outside'),
])
def test_malformed_world_names_the_problem(data, problem):
    with pytest.raises(WorldFileError) as e:
        parse_world(data, 'bad.yaml')
    assert 'bad.yaml' in str(e.value) and problem in str(e.value)


def test_rooms_have_their_doors(world):
    assert world.room('room3').doors == ((10.0, 5.5),)
    assert all(r.doors for r in world.rooms)
    assert parse_world(dict(minimal(), rooms=[{'name': 'r', 'reference': [1, 1],
                                               'bounds': [0, 0, 2, 2]}])).rooms[0].doors == ()


def test_missing_and_invalid_files(tmp_path):
    with pytest.raises(WorldFileError, match='no such file'):
        load_world(str(tmp_path / 'nope.yaml'))
    bad = tmp_path / 'bad.yaml'
    bad.write_text('walls: [unclosed')
    with pytest.raises(WorldFileError, match='not valid yaml'):
        load_world(str(bad))
    good = tmp_path / 'good.yaml'
    good.write_text(yaml.safe_dump(minimal(walls=[{'segment': [0, 0, 4, 0]}])))
    w = load_world(str(good))
    assert len(w.walls) == 1 and isinstance(w.walls[0], Box)
