#!/usr/bin/env python3
"""Writes the test worlds of this folder (world-file schema: config/world.yaml).

Each world tests one thing the planner must handle on its map alone: doorways of
0.8 / 0.9 / 1.0 / 1.2 m (between the wall ends), a long corridor with rooms off it,
a U-shaped trap, cluttered rooms (tables as boxes, chairs as cylinders), a marker
hidden behind a crate, a dead-end room, rooms listed in a zig-zag order, a room whose
reference point lies inside a table. No world gives doors: the planner finds the
openings on the SLAM map. Run it again after editing: ``python3 generate.py``.
Each file's ``mission`` key (ignored by the world loader) gives the rooms and the
wanted marker bench/bench_worlds.py runs.
"""
import math
import os

import yaml

HERE = os.path.dirname(os.path.abspath(__file__))


def wall_x(x, y0, y1, gaps=()):
    """Segments of a wall along y at ``x`` from y0 to y1, with openings (centre, width)."""
    return _split(y0, y1, gaps, lambda a, b: [x, a, x, b])


def wall_y(y, x0, x1, gaps=()):
    """Segments of a wall along x at ``y`` from x0 to x1, with openings (centre, width)."""
    return _split(x0, x1, gaps, lambda a, b: [a, y, b, y])


def _split(a0, a1, gaps, seg):
    out, a = [], a0
    for c, w in sorted(gaps):
        if c - w / 2 > a:
            out.append(seg(a, c - w / 2))
        a = c + w / 2
    if a < a1:
        out.append(seg(a, a1))
    return out


def outer(w, h):
    return wall_y(0, 0, w) + wall_y(h, 0, w) + wall_x(0, 0, h) + wall_x(w, 0, h)


def marker(mid, x, y, facing):
    return {'id': mid, 'position': [round(x, 3), round(y, 3)], 'height': 0.3, 'size': 0.16,
            'facing': round(facing, 7)}


def room(name, ref, bounds):
    return {'name': name, 'reference': list(ref), 'bounds': list(bounds)}


def world(name, comment, w, h, start, walls, rooms, markers, obstacles=(), mission=None):
    return name, comment, {
        'name': name, 'bounds': [-0.5, -0.5, w + 0.5, h + 0.5],
        'start': {'x': start[0], 'y': start[1], 'yaw': start[2]},
        'wall_thickness': 0.1, 'wall_height': 1.0,
        'walls': [{'segment': [round(v, 3) for v in s]} for s in walls],
        'obstacles': list(obstacles), 'rooms': rooms, 'markers': markers,
        'mission': mission}


PI = math.pi
W = []

# --- doorways: two rooms, the start off the line through the door
for width in (0.8, 0.9, 1.0, 1.2):
    W.append(world(
        'doorway_%03d' % round(width * 100),
        'Two rooms 4 x 5 m joined by one doorway %.1f m wide (between the wall ends) at '
        'y = 2.5; the robot starts in the west room\'s corner, so the straight pull to '
        'the east room\'s reference point meets the wall. The marker, on the east '
        'room\'s north wall, is too far and too oblique to be read from the doorway.' % width,
        8.0, 5.0, (1.2, 4.0, 0.0),
        outer(8, 5) + wall_x(4.0, 0, 5, [(2.5, width)]),
        [room('west', (2.0, 2.5), (0, 0, 4, 5)), room('east', (6.0, 2.5), (4, 0, 8, 5))],
        [marker('id1', 7.6, 4.95, -PI / 2)],
        mission={'rooms': ['east'], 'wanted_marker': 'id1'}))

# --- a long corridor (14 m x 1.6 m) with three rooms off it, 1 m doorways
W.append(world(
    'corridor', 'A corridor 14 m long, 1.6 m wide, along the south; three rooms north of '
    'it with 1.0 m doorways; the wanted marker is in the farthest room.',
    14.0, 5.0, (1.0, 0.8, 0.0),
    outer(14, 5) + wall_y(1.6, 0, 14, [(2.3, 1.0), (7.0, 1.0), (11.7, 1.0)])
    + wall_x(4.65, 1.6, 5) + wall_x(9.35, 1.6, 5),
    [room('room_a', (2.3, 3.3), (0, 1.6, 4.65, 5)), room('room_b', (7.0, 3.3), (4.65, 1.6, 9.35, 5)),
     room('room_c', (11.7, 3.3), (9.35, 1.6, 14, 5))],
    [marker('id3', 0.05, 4.2, 0.0), marker('id2', 9.3, 4.3, PI), marker('id1', 13.95, 4.2, PI)],
    mission={'rooms': ['room_a', 'room_b', 'room_c'], 'wanted_marker': 'id1'}))

# --- a U-shaped trap between the start and the goal
W.append(world(
    'u_trap', 'A U open towards the start lies on the straight line to the goal room: '
    'the potential field\'s textbook local minimum.',
    9.0, 6.0, (1.2, 3.0, 0.0),
    outer(9, 6) + [[4.5, 1.8, 4.5, 4.2], [3.0, 1.8, 4.5, 1.8], [3.0, 4.2, 4.5, 4.2]]
    + wall_x(6.5, 0, 6, [(5.0, 1.0)]),
    [room('west_side', (1.2, 3.0), (0, 0, 6.5, 6)), room('east_side', (7.7, 3.0), (6.5, 0, 9, 6))],
    [marker('id1', 8.95, 1.5, PI)],
    mission={'rooms': ['east_side'], 'wanted_marker': 'id1'}))

# --- cluttered rooms: tables (boxes) and chairs (cylinders)
clutter = []
for i, (tx, ty) in enumerate(((5.0, 1.6), (5.0, 4.4), (7.6, 3.0))):
    clutter.append({'name': 'table_%d' % i, 'type': 'box', 'centre': [tx, ty],
                    'size': [1.2, 0.8, 0.75]})
    for j, (dx, dy) in enumerate(((-0.9, 0.0), (0.9, 0.0))):
        clutter.append({'name': 'chair_%d_%d' % (i, j), 'type': 'cylinder',
                        'centre': [round(tx + dx, 2), round(ty + dy, 2)], 'radius': 0.22,
                        'height': 0.45})
W.append(world(
    'cluttered', 'A dining room 6 x 6 m with three tables (boxes) and six chairs '
    '(cylinders), entered by a 1.0 m doorway from the start room.',
    9.0, 6.0, (1.5, 1.0, 0.0),
    outer(9, 6) + wall_x(3.0, 0, 6, [(3.0, 1.0)]),
    [room('start_room', (1.5, 3.0), (0, 0, 3, 6)), room('dining', (6.3, 3.0), (3, 0, 9, 6))],
    [marker('id1', 8.95, 5.2, PI)], clutter,
    mission={'rooms': ['dining'], 'wanted_marker': 'id1'}))

# --- a marker hidden behind a crate: the routine's spins do not see it
W.append(world(
    'hidden_marker', 'The marker on the east wall is behind a crate (higher than the '
    'marker) as seen from the reference point and from most of the room, and a shelf '
    'hides it from the west: it can be read only from the room\'s south-east part.',
    10.0, 6.0, (1.5, 3.0, 0.0),
    outer(10, 6) + wall_x(4.0, 0, 6, [(3.0, 1.0)]),
    [room('start_room', (1.5, 3.0), (0, 0, 4, 6)), room('store', (6.0, 4.5), (4, 0, 10, 6))],
    [marker('id1', 9.95, 0.8, PI)],
    [{'name': 'crate', 'type': 'box', 'centre': [9.2, 1.7], 'size': [0.4, 1.0, 0.6]},
     {'name': 'shelf', 'type': 'box', 'centre': [7.0, 1.6], 'size': [0.4, 2.4, 1.2]}],
    mission={'rooms': ['store'], 'wanted_marker': 'id1'}))

# --- a dead-end room first (no marker), then the marker's room
W.append(world(
    'dead_end', 'A narrow dead-end room (1.5 m wide, 4 m deep, 0.9 m doorway) with no '
    'marker is listed first; the wanted marker is in the other room.',
    10.0, 6.0, (1.0, 1.0, 0.0),
    outer(10, 6) + wall_y(2.0, 0, 10, [(1.2, 1.0), (7.0, 0.9)]) + wall_x(6.25, 2, 6)
    + wall_x(7.75, 2, 6),
    [room('dead_end', (7.0, 4.0), (6.25, 2, 7.75, 6)), room('office', (3.0, 4.0), (0, 2, 6.25, 6))],
    [marker('id1', 0.05, 5.0, 0.0)],
    mission={'rooms': ['dead_end', 'office'], 'wanted_marker': 'id1'}))

# --- rooms listed in a zig-zag order across a hall
zz_walls = outer(12, 8) + wall_y(3.0, 0, 12, [(2.0, 1.0), (6.0, 1.0), (10.0, 1.0)]) \
    + wall_y(5.0, 0, 12, [(2.0, 1.0), (6.0, 1.0), (10.0, 1.0)]) \
    + wall_x(4, 0, 3) + wall_x(8, 0, 3) + wall_x(4, 5, 8) + wall_x(8, 5, 8)
W.append(world(
    'zigzag', 'A hall (y 3-5) with three rooms south and three north of it, 1.0 m '
    'doorways; the mission lists them south-east, north-west, south-west, north-east, '
    'so every leg crosses the hall.',
    12.0, 8.0, (6.0, 4.0, 0.0), zz_walls,
    [room('south_w', (2.0, 1.5), (0, 0, 4, 3)), room('south_e', (10.0, 1.5), (8, 0, 12, 3)),
     room('north_w', (2.0, 6.5), (0, 5, 4, 8)), room('north_e', (10.0, 6.5), (8, 5, 12, 8))],
    [marker('id4', 11.95, 0.8, PI), marker('id3', 0.05, 7.2, 0.0), marker('id2', 0.05, 0.8, 0.0),
     marker('id1', 11.95, 7.2, PI)],
    mission={'rooms': ['south_e', 'north_w', 'south_w', 'north_e'], 'wanted_marker': 'id1'}))

# --- a room whose reference point lies inside a table
W.append(world(
    'reference_in_furniture', 'The meeting room\'s reference point (6.5, 3.0) is inside '
    'its table: the robot explores from the nearest free place instead.',
    9.0, 6.0, (1.5, 3.0, 0.0),
    outer(9, 6) + wall_x(3.5, 0, 6, [(1.5, 1.0)]),
    [room('start_room', (1.5, 3.0), (0, 0, 3.5, 6)), room('meeting', (6.5, 3.0), (3.5, 0, 9, 6))],
    [marker('id1', 8.95, 5.0, PI)],
    [{'name': 'meeting_table', 'type': 'box', 'centre': [6.5, 3.0], 'size': [2.0, 1.0, 0.75]}],
    mission={'rooms': ['meeting'], 'wanted_marker': 'id1'}))


def write(path, comment, data):
    with open(path, 'w') as f:
        f.write('# %s\n# Written by test/worlds/generate.py (edit that, run it again).\n'
                % comment)
        yaml.safe_dump(data, f, sort_keys=False, default_flow_style=None, width=100)
    print(path)


def mission_of(data):
    """The world's mission file (planning/mission_file.py): the rooms, bounds, start,
    room order and wanted marker, what the report's robot is told, and nothing else."""
    m = data.get('mission') or {}
    return {'name': data['name'], 'bounds': data['bounds'], 'start': data['start'],
            'rooms': [{k: r[k] for k in ('name', 'reference', 'bounds')} for r in data['rooms']],
            'order': list(m.get('rooms') or [r['name'] for r in data['rooms']]),
            'wanted_marker': m.get('wanted_marker', 'id1')}


def main():
    os.makedirs(os.path.join(HERE, 'missions'), exist_ok=True)
    for name, comment, data in W:
        write(os.path.join(HERE, name + '.yaml'), comment, data)
        write(os.path.join(HERE, 'missions', name + '.yaml'),
              'The mission on %s for the planner: rooms, bounds, start, room order, wanted '
              'marker (no walls, obstacles, doors or markers).' % name, mission_of(data))


if __name__ == '__main__':
    main()
