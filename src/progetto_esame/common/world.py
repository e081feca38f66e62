"""The world as data: walls, obstacles, rooms, markers and start pose from a yaml file.

The simulator builds its pybullet scene from a :class:`World`; the evaluation uses
the same object for the ground truth: :func:`rasterize` turns it into a true
occupancy grid and :meth:`World.raycast` gives exact laser distances, with no
simulator at all (handy for unit tests of the planner and the SLAM).

Units are metres and radians; coordinates are the world frame, which is also the
``map`` and (at start) the ``odom`` frame of the robot.
"""
import math
from dataclasses import dataclass, field
from typing import Any, List, Optional, Sequence, Tuple

import numpy as np
import yaml

from .geometry import point_segment_distance
from .paths import package_path

__all__ = ['WorldFileError', 'Box', 'Cylinder', 'Room', 'Marker', 'World',
           'load_world', 'parse_world', 'rasterize', 'default_world_path', 'distance_to_solids']


class WorldFileError(ValueError):
    """A world file is missing or malformed; the message names the file and the problem."""

    def __init__(self, path, problem):
        super().__init__('world file %s: %s' % (path, problem))
        self.path = path
        self.problem = problem


@dataclass
class Box:
    """A box standing on the floor (or at height ``z``): footprint centre, size, yaw."""
    name: str
    cx: float
    cy: float
    sx: float
    sy: float
    sz: float
    yaw: float = 0.0
    z: float = 0.0
    kind: str = 'obstacle'  # 'wall' or 'obstacle'

    def corners(self) -> np.ndarray:
        """The footprint's four corners, counter-clockwise, shape (4, 2)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hx, hy = self.sx / 2.0, self.sy / 2.0
        local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
        rot = np.array([[c, -s], [s, c]])
        return local @ rot.T + np.array([self.cx, self.cy])

    def spans(self, height: Optional[float]) -> bool:
        """True when the box crosses the horizontal plane at ``height`` (None: always)."""
        return height is None or self.z <= height <= self.z + self.sz


@dataclass
class Cylinder:
    """A vertical cylinder: centre, radius, height, base height ``z``."""
    name: str
    cx: float
    cy: float
    radius: float
    height: float
    z: float = 0.0
    kind: str = 'obstacle'

    def spans(self, height: Optional[float]) -> bool:
        """True when the cylinder crosses the horizontal plane at ``height``."""
        return height is None or self.z <= height <= self.z + self.height


@dataclass
class Room:
    """A room to explore: its name, reference point and axis-aligned bounds, and the
    doorways (points in the opening) a robot goes through to leave or enter it."""
    name: str
    reference: Tuple[float, float]
    bounds: Tuple[float, float, float, float]  # xmin, ymin, xmax, ymax
    doors: Tuple[Tuple[float, float], ...] = ()

    def contains(self, x: float, y: float) -> bool:
        """True when (x, y) lies inside the room's bounds."""
        xmin, ymin, xmax, ymax = self.bounds
        return xmin <= x <= xmax and ymin <= y <= ymax


@dataclass
class Marker:
    """A QR marker: the text it encodes, where it hangs and which way it faces."""
    id: str
    x: float
    y: float
    height: float
    size: float
    facing: float


@dataclass
class World:
    """Everything the simulator and the evaluation need to know about a world."""
    name: str
    path: str
    bounds: Tuple[float, float, float, float]
    start: Tuple[float, float, float]
    walls: List[Box] = field(default_factory=list)
    obstacles: List[object] = field(default_factory=list)
    rooms: List[Room] = field(default_factory=list)
    markers: List[Marker] = field(default_factory=list)

    @property
    def solids(self) -> list:
        """Walls and obstacles together."""
        return list(self.walls) + list(self.obstacles)

    def room(self, name: str) -> Room:
        """The room called ``name`` (KeyError naming the known rooms otherwise)."""
        for r in self.rooms:
            if r.name == name:
                return r
        raise KeyError('no room %r in world %s (rooms: %s)'
                       % (name, self.name, ', '.join(r.name for r in self.rooms)))

    def marker(self, marker_id: str) -> Marker:
        """The marker with text ``marker_id``."""
        for m in self.markers:
            if m.id == marker_id:
                return m
        raise KeyError('no marker %r in world %s' % (marker_id, self.name))

    def room_at(self, x: float, y: float) -> Optional[Room]:
        """The room containing (x, y), or None in the corridors."""
        for r in self.rooms:
            if r.contains(x, y):
                return r
        return None

    def inside(self, x: float, y: float) -> bool:
        """True when (x, y) is inside the world's bounds."""
        xmin, ymin, xmax, ymax = self.bounds
        return xmin <= x <= xmax and ymin <= y <= ymax

    def segments(self, height: Optional[float] = None) -> np.ndarray:
        """Edges of every solid's footprint crossing ``height``: array (N, 4) of x1 y1 x2 y2.

        Cylinders are approximated by 24-gons (error < 1 % of the radius)."""
        segs = []
        for s in self.solids:
            if not s.spans(height):
                continue
            if isinstance(s, Box):
                c = s.corners()
            else:
                a = np.linspace(0.0, 2 * math.pi, 24, endpoint=False)
                c = np.stack([s.cx + s.radius * np.cos(a), s.cy + s.radius * np.sin(a)], 1)
            segs.append(np.hstack([c, np.roll(c, -1, axis=0)]))
        if not segs:
            return np.zeros((0, 4))
        return np.vstack(segs)

    def raycast(self, x: float, y: float, angles: Sequence[float], max_range: float,
                height: Optional[float] = None, min_range: float = 0.0) -> np.ndarray:
        """Exact 2D distances from (x, y) along world-frame ``angles`` to the first solid.

        Rays that meet nothing closer than ``max_range`` (or start inside ``min_range``
        of their hit) give ``inf``, like a real laser's no-return (REP 117)."""
        segs = self.segments(height)
        ang = np.asarray(angles, dtype=float)
        d = np.stack([np.cos(ang), np.sin(ang)], 1)            # (R, 2)
        p = segs[:, :2]                                         # (S, 2)
        e = segs[:, 2:] - segs[:, :2]                           # (S, 2)
        w = p - np.array([x, y])                                # (S, 2)
        denom = d[:, 0:1] * e[None, :, 1] - d[:, 1:2] * e[None, :, 0]   # cross(d, e)
        with np.errstate(divide='ignore', invalid='ignore'):
            t = (w[None, :, 0] * e[None, :, 1] - w[None, :, 1] * e[None, :, 0]) / denom
            u = (w[None, :, 0] * d[:, 1:2] - w[None, :, 1] * d[:, 0:1]) / denom
        ok = (np.abs(denom) > 1e-12) & (t >= min_range) & (u >= 0.0) & (u <= 1.0)
        t = np.where(ok, t, np.inf).min(axis=1) if len(segs) else np.full(len(ang), np.inf)
        t[t > max_range] = np.inf
        return t


def default_world_path() -> str:
    """Path of the report's world, config/world.yaml of this package's source tree."""
    return package_path('config', 'world.yaml')


def _num(path, what, v):
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise WorldFileError(path, '%s must be a number, got %r' % (what, v))
    if not math.isfinite(f):
        raise WorldFileError(path, '%s must be finite, got %r' % (what, v))
    return f


def _vec(path, what, v, n):
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise WorldFileError(path, '%s must be a list of %d numbers, got %r' % (what, n, v))
    return [_num(path, '%s[%d]' % (what, i), x) for i, x in enumerate(v)]


def _positive(path, what, v):
    f = _num(path, what, v)
    if f <= 0:
        raise WorldFileError(path, '%s must be > 0, got %r' % (what, v))
    return f


def parse_world(data: Any, path: str = '<string>') -> World:
    """Builds a :class:`World` from the parsed yaml ``data``; raises WorldFileError."""
    if not isinstance(data, dict):
        raise WorldFileError(path, 'top level must be a mapping, got %s' % type(data).__name__)
    for key in ('bounds', 'start', 'walls'):
        if key not in data:
            raise WorldFileError(path, 'missing required key %r' % key)
    bounds = _vec(path, 'bounds', data['bounds'], 4)
    if bounds[2] <= bounds[0] or bounds[3] <= bounds[1]:
        raise WorldFileError(path, 'bounds must be [xmin, ymin, xmax, ymax] with min < max')
    st = data['start']
    if not isinstance(st, dict) or not {'x', 'y'} <= set(st):
        raise WorldFileError(path, 'start must be a mapping with x, y and optional yaw')
    start = (_num(path, 'start.x', st['x']), _num(path, 'start.y', st['y']),
             _num(path, 'start.yaw', st.get('yaw', 0.0)))
    thick = _positive(path, 'wall_thickness', data.get('wall_thickness', 0.1))
    wall_h = _positive(path, 'wall_height', data.get('wall_height', 2.0))
    world = World(name=str(data.get('name', 'world')), path=path,
                  bounds=tuple(bounds), start=start)

    walls = data['walls']
    if not isinstance(walls, list):
        raise WorldFileError(path, 'walls must be a list')
    for i, w in enumerate(walls):
        if not isinstance(w, dict) or 'segment' not in w:
            raise WorldFileError(path, 'walls[%d] needs a segment [x1, y1, x2, y2]' % i)
        x1, y1, x2, y2 = _vec(path, 'walls[%d].segment' % i, w['segment'], 4)
        length = math.hypot(x2 - x1, y2 - y1)
        if length <= 0:
            raise WorldFileError(path, 'walls[%d] has zero length' % i)
        t = _positive(path, 'walls[%d].thickness' % i, w.get('thickness', thick))
        h = _positive(path, 'walls[%d].height' % i, w.get('height', wall_h))
        # the wall's box spans exactly the segment, as Gazebo's wall links do
        world.walls.append(Box(name=str(w.get('name', 'wall_%d' % i)),
                               cx=(x1 + x2) / 2, cy=(y1 + y2) / 2, sx=length, sy=t,
                               sz=h, yaw=math.atan2(y2 - y1, x2 - x1), kind='wall'))

    for i, o in enumerate(data.get('obstacles') or []):
        what = 'obstacles[%d]' % i
        if not isinstance(o, dict) or 'centre' not in o:
            raise WorldFileError(path, '%s needs a type and a centre [x, y]' % what)
        cx, cy = _vec(path, what + '.centre', o['centre'], 2)
        kind = o.get('type', 'box')
        name = str(o.get('name', 'obstacle_%d' % i))
        z = _num(path, what + '.z', o.get('z', 0.0))
        if kind == 'box':
            sx, sy, sz = _vec(path, what + '.size', o.get('size'), 3)
            for nm, v in (('size x', sx), ('size y', sy), ('size z', sz)):
                _positive(path, '%s.%s' % (what, nm), v)
            world.obstacles.append(Box(name, cx, cy, sx, sy, sz,
                                       _num(path, what + '.yaw', o.get('yaw', 0.0)), z))
        elif kind == 'cylinder':
            world.obstacles.append(Cylinder(
                name, cx, cy, _positive(path, what + '.radius', o.get('radius')),
                _positive(path, what + '.height', o.get('height')), z))
        else:
            raise WorldFileError(path, '%s.type must be box or cylinder, got %r' % (what, kind))

    for i, r in enumerate(data.get('rooms') or []):
        what = 'rooms[%d]' % i
        if not isinstance(r, dict) or not {'name', 'reference', 'bounds'} <= set(r):
            raise WorldFileError(path, '%s needs name, reference and bounds' % what)
        ref = _vec(path, what + '.reference', r['reference'], 2)
        rb = _vec(path, what + '.bounds', r['bounds'], 4)
        doors = r.get('doors') or []
        if not isinstance(doors, list):
            raise WorldFileError(path, '%s.doors must be a list of [x, y], got %r' % (what, doors))
        doors = [tuple(_vec(path, '%s.doors[%d]' % (what, j), d, 2)) for j, d in enumerate(doors)]
        world.rooms.append(Room(str(r['name']), tuple(ref), tuple(rb), tuple(doors)))
        for pt, name in [(ref, 'reference')] + [(d, 'door') for d in doors]:
            if not world.inside(*pt):
                raise WorldFileError(path, '%s %s %s is outside the world bounds'
                                     % (what, name, list(pt)))

    for i, m in enumerate(data.get('markers') or []):
        what = 'markers[%d]' % i
        if not isinstance(m, dict) or not {'id', 'position'} <= set(m):
            raise WorldFileError(path, '%s needs id and position' % what)
        x, y = _vec(path, what + '.position', m['position'], 2)
        world.markers.append(Marker(str(m['id']), x, y,
                                    _positive(path, what + '.height', m.get('height', 0.3)),
                                    _positive(path, what + '.size', m.get('size', 0.16)),
                                    _num(path, what + '.facing', m.get('facing', 0.0))))
    if not world.inside(start[0], start[1]):
        raise WorldFileError(path, 'start (%g, %g) is outside the world bounds' % start[:2])
    return world


def load_world(path: Optional[str] = None) -> World:
    """Reads and checks a world yaml file (default: the report's world)."""
    path = path or default_world_path()
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except FileNotFoundError:
        raise WorldFileError(path, 'no such file')
    except OSError as e:
        raise WorldFileError(path, 'cannot be read: %s' % e.strerror)
    except yaml.YAMLError as e:
        raise WorldFileError(path, 'is not valid yaml: %s' % str(e).replace('\n', ' '))
    return parse_world(data, path)


def _box_overlaps_cells(box: Box, cx: np.ndarray, cy: np.ndarray, half: float) -> np.ndarray:
    """Separating-axis test of a (rotated) box footprint against axis-aligned cells."""
    corners = box.corners()
    # cell axes x, y: the box's projection against the cell's
    eps = 1e-9 * max(1.0, half)   # overlaps must have an area: touching edges do not count
    over = ((corners[:, 0].min() < cx + half - eps) & (corners[:, 0].max() > cx - half + eps)
            & (corners[:, 1].min() < cy + half - eps) & (corners[:, 1].max() > cy - half + eps))
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    for ax, hb in (((c, s), box.sx / 2.0), ((-s, c), box.sy / 2.0)):
        centre = (cx - box.cx) * ax[0] + (cy - box.cy) * ax[1]
        cell_r = half * (abs(ax[0]) + abs(ax[1]))
        over &= np.abs(centre) < hb + cell_r - eps
    return over


def rasterize(world: World, resolution: float, origin: Tuple[float, float],
              shape: Tuple[int, int], height: Optional[float] = None) -> np.ndarray:
    """The true occupancy grid: True where a cell overlaps a wall or obstacle.

    ``origin`` is the world position of the lower-left corner of cell (0, 0) and
    ``shape`` is (rows, cols): row i covers y in [oy + i res, oy + (i+1) res), as in a
    nav_msgs/OccupancyGrid. ``height`` keeps only solids crossing that plane (the
    laser's height, say); None keeps all. A cell that only touches a solid's edge is
    free."""
    rows, cols = int(shape[0]), int(shape[1])
    if resolution <= 0 or rows <= 0 or cols <= 0:
        raise ValueError('resolution and shape must be positive')
    ox, oy = float(origin[0]), float(origin[1])
    grid = np.zeros((rows, cols), dtype=bool)
    half = resolution / 2.0
    for s in world.solids:
        if not s.spans(height):
            continue
        if isinstance(s, Box):
            pts = s.corners()
            xmin, ymin = pts.min(axis=0)
            xmax, ymax = pts.max(axis=0)
        else:
            xmin, ymin = s.cx - s.radius, s.cy - s.radius
            xmax, ymax = s.cx + s.radius, s.cy + s.radius
        c0 = max(int(math.floor((xmin - ox) / resolution)) - 1, 0)
        c1 = min(int(math.floor((xmax - ox) / resolution)) + 2, cols)
        r0 = max(int(math.floor((ymin - oy) / resolution)) - 1, 0)
        r1 = min(int(math.floor((ymax - oy) / resolution)) + 2, rows)
        if c0 >= c1 or r0 >= r1:
            continue
        cx = ox + (np.arange(c0, c1) + 0.5) * resolution
        cy = oy + (np.arange(r0, r1) + 0.5) * resolution
        CX, CY = np.meshgrid(cx, cy)
        if isinstance(s, Box):
            occ = _box_overlaps_cells(s, CX, CY, half)
        else:
            dx = np.maximum(np.abs(CX - s.cx) - half, 0.0)
            dy = np.maximum(np.abs(CY - s.cy) - half, 0.0)
            occ = dx * dx + dy * dy < s.radius * s.radius
        grid[r0:r1, c0:c1] |= occ
    return grid


def distance_to_solids(world: World, x: float, y: float) -> float:
    """Distance (m) from (x, y) to the nearest footprint edge of a wall or obstacle;
    0 when the point lies inside one."""
    segs = world.segments()
    if len(segs) == 0:
        return math.inf
    d = float(point_segment_distance(x, y, segs))
    for s in world.solids:
        if hasattr(s, 'corners'):
            c = s.corners()
            # inside a convex footprint: on the left of every counter-clockwise edge
            ex, ey = np.roll(c, -1, 0)[:, 0] - c[:, 0], np.roll(c, -1, 0)[:, 1] - c[:, 1]
            if np.all(ex * (y - c[:, 1]) - ey * (x - c[:, 0]) >= 0.0):
                return 0.0
        elif math.hypot(x - s.cx, y - s.cy) <= s.radius:
            return 0.0
    return d
