"""Global planner on the SLAM map: shortest paths on the inflated occupancy grid (no ROS).

The planner knows only the map (nav_msgs/OccupancyGrid values: -1 unknown, 0..100
occupancy %), never the world file. :class:`CostMap` turns the map into a planning
grid at ``plan_resolution`` (a coarse cell is occupied when any map cell in it is,
free when any is free, else unknown), inflates the occupied cells by the robot's
radius (from the URDF) plus ``margin`` (those cells are lethal: the robot's centre
never goes there), and adds a cost that falls linearly from ``1 + clearance_weight``
at the lethal border to 1 at ``clearance_soft`` metres from the nearest obstacle, so
paths keep to the middle of doorways and corridors. Unknown cells are passable at
``unknown_cost`` times the cost (optimistic planning, as move_base's
``allow_unknown``).

:class:`GlobalPlanner` runs Dijkstra (scipy.sparse.csgraph, 8-connected, edge
weight = length x mean cost of its two cells) from the goal over the whole grid: one
run gives the distance to the goal from every cell, so the path from wherever the
robot is now is read off the predecessor tree without planning again; it is
recomputed when a new map arrives (and the old path crosses a cell that became
lethal), or when cells are marked blocked (a local minimum).

:func:`lookahead_point` gives the attractive goal for the potential field: the point
``lookahead`` metres along the path. :func:`path_clearance` gives the narrowest
clearance along the next stretch of path, which the navigator uses to shrink the
field's eta_0 in a doorway. :func:`find_frontiers` finds the frontiers between free
and unknown space inside a room's bounds (explore_lite's definition).

Distances in metres, coordinates in the map frame.
"""
import math
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from ..common.reproducible import hypot_xy

__all__ = ['PlannerParams', 'CostMap', 'GlobalPlanner', 'lookahead_point', 'path_length',
           'path_clearance', 'Frontier', 'find_frontiers', 'pad_map']

UNKNOWN, FREE, OCCUPIED = -1, 0, 1


@dataclass
class PlannerParams:
    """Numbers of the global planner (this project's; the report has no global planner)."""
    plan_resolution: float = 0.1     # m: planning cell (the SLAM map's 0.05 m, pooled 2 x 2)
    robot_radius: float = 0.165      # m: from the URDF (the base cylinder)
    margin: float = 0.08             # m added to the radius: lethal = closer than 0.245 m
    clearance_soft: float = 0.7      # m: beyond this from obstacles a cell costs 1
    clearance_weight: float = 4.0    # extra cost at the lethal border (keeps to the middle)
    unknown_cost: float = 2.0        # cost factor of unknown cells (passable, optimistic)
    occupied_threshold: int = 65     # map value >= this is occupied (map_server's 0.65)
    free_threshold: int = 20         # map value in [0, this) is free (map_server's 0.196)
    lookahead: float = 0.8           # m along the path: the potential field's goal
    blocked_radius: float = 0.25     # m: disc marked blocked ahead of a stuck robot
    blocked_time: float = 90.0       # s: how long a blocked mark lasts


def _pool(cls: np.ndarray, f: int) -> np.ndarray:
    """Coarse classes from fine ones by ``f x f`` pooling: occupied if any, free if any, else unknown."""
    h, w = cls.shape
    H, W = -(-h // f), -(-w // f)
    pad = np.full((H * f, W * f), UNKNOWN, np.int8)
    pad[:h, :w] = cls
    blocks = pad.reshape(H, f, W, f).swapaxes(1, 2).reshape(H, W, f * f)
    out = np.full((H, W), UNKNOWN, np.int8)
    out[(blocks == FREE).any(2)] = FREE
    out[(blocks == OCCUPIED).any(2)] = OCCUPIED
    return out


def pad_map(data: np.ndarray, resolution: float, origin: Sequence[float],
            extent: Optional[Sequence[float]], multiple: int = 1
            ) -> Tuple[np.ndarray, Tuple[float, float]]:
    """``data`` grown with unknown cells (-1) until it covers ``extent`` (xmin, ymin,
    xmax, ymax, m), and its new origin (x, y). The SLAM map covers only what the laser
    has seen (gmapping grows it as it goes): a goal beyond it, e.g. a room's reference
    point behind a wall, has to lie on the planning grid to be planned to
    optimistically through the unknown. Each pad is a multiple of ``multiple`` cells,
    so the coarse planning cells keep their place when the map grows."""
    data = np.asarray(data)
    if extent is None:
        return data, (float(origin[0]), float(origin[1]))
    res = float(resolution)
    h, w = data.shape
    x0, y0 = float(origin[0]), float(origin[1])
    m = max(1, int(multiple))

    def cells(d):                        # m of missing extent -> cells, rounded up to m
        n = int(math.ceil(max(0.0, d) / res - 1e-9))
        return -(-n // m) * m
    left, bottom = cells(x0 - extent[0]), cells(y0 - extent[1])
    right, top = cells(extent[2] - (x0 + w * res)), cells(extent[3] - (y0 + h * res))
    if not (left or bottom or right or top):
        return data, (x0, y0)
    out = np.full((h + bottom + top, w + left + right), -1, dtype=data.dtype)
    out[bottom:bottom + h, left:left + w] = data
    return out, (x0 - left * res, y0 - bottom * res)


class CostMap:
    """The planning grid of one map: classes, clearance, lethal mask, cell cost."""

    def __init__(self, data: np.ndarray, resolution: float, origin: Sequence[float],
                 p: PlannerParams = PlannerParams()):
        data = np.asarray(data)
        fine = np.full(data.shape, UNKNOWN, np.int8)
        fine[(data >= 0) & (data < p.free_threshold)] = FREE
        fine[data >= p.occupied_threshold] = OCCUPIED
        f = max(1, int(round(p.plan_resolution / float(resolution))))
        self.p = p
        self.resolution = float(resolution) * f
        self.origin = (float(origin[0]), float(origin[1]))
        self.cls = _pool(fine, f) if f > 1 else fine
        self.blocked = np.zeros(self.cls.shape, bool)
        self.update_costs()

    @property
    def shape(self) -> Tuple[int, int]:
        return self.cls.shape

    def update_costs(self) -> None:
        """Clearance (m to the nearest occupied or blocked cell), lethal mask and cost."""
        solid = (self.cls == OCCUPIED) | self.blocked
        if solid.any():
            self.clearance = ndimage.distance_transform_edt(~solid) * self.resolution
        else:
            self.clearance = np.full(self.cls.shape, np.inf)
        p = self.p
        self.lethal = self.clearance < p.robot_radius + p.margin
        inner = p.robot_radius + p.margin
        soft = max(p.clearance_soft - inner, 1e-6)
        closeness = np.clip((p.clearance_soft - self.clearance) / soft, 0.0, 1.0)
        cost = 1.0 + p.clearance_weight * closeness
        cost[self.cls == UNKNOWN] *= p.unknown_cost
        self.cost = cost

    def cell(self, x: float, y: float) -> Tuple[int, int]:
        """(row, col) of the point (x, y), possibly outside the grid."""
        return (int(math.floor((y - self.origin[1]) / self.resolution)),
                int(math.floor((x - self.origin[0]) / self.resolution)))

    def inside(self, rc: Tuple[int, int]) -> bool:
        return 0 <= rc[0] < self.shape[0] and 0 <= rc[1] < self.shape[1]

    def centre(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Map-frame centres (N, 2) of cells."""
        return np.stack([self.origin[0] + (np.asarray(cols) + 0.5) * self.resolution,
                         self.origin[1] + (np.asarray(rows) + 0.5) * self.resolution], -1)

    def state_at(self, x: float, y: float) -> str:
        """'outside', 'occupied', 'inflated', 'unknown' or 'free' at (x, y): what a goal there is."""
        rc = self.cell(x, y)
        if not self.inside(rc):
            return 'outside'
        if self.cls[rc] == OCCUPIED:
            return 'occupied'
        if self.lethal[rc]:
            return 'inflated'
        return 'unknown' if self.cls[rc] == UNKNOWN else 'free'

    def mark_blocked(self, x: float, y: float, radius: float, update: bool = True) -> None:
        """Marks the cells within ``radius`` of (x, y) as blocked (a local minimum's cause);
        ``update`` recomputes the costs at once (False: the caller does, after several)."""
        r0, c0 = self.cell(x, y)
        n = int(math.ceil(radius / self.resolution))
        rr, cc = np.mgrid[r0 - n:r0 + n + 1, c0 - n:c0 + n + 1]
        ok = ((rr >= 0) & (rr < self.shape[0]) & (cc >= 0) & (cc < self.shape[1])
              & (np.hypot(rr - r0, cc - c0) * self.resolution <= radius))
        self.blocked[rr[ok], cc[ok]] = True
        if update:
            self.update_costs()

    def graph(self) -> csr_matrix:
        """The 8-connected graph of the passable (not lethal) cells, edge weight = length x
        mean cost of its two cells."""
        h, w = self.shape
        ok = ~self.lethal
        idx = np.arange(h * w).reshape(h, w)
        rows, cols, wts = [], [], []
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            c0, c1 = max(0, -dc), w - max(0, dc)
            a = (slice(0, h - dr), slice(c0, c1))
            b = (slice(dr, h), slice(c0 + dc, c1 + dc))
            m = ok[a] & ok[b]
            length = math.hypot(dr, dc) * self.resolution
            wt = length * 0.5 * (self.cost[a] + self.cost[b])
            rows.append(idx[a][m])
            cols.append(idx[b][m])
            wts.append(wt[m])
        r, c, wt = np.concatenate(rows), np.concatenate(cols), np.concatenate(wts)
        return csr_matrix((np.concatenate([wt, wt]), (np.concatenate([r, c]),
                                                      np.concatenate([c, r]))), shape=(h * w, h * w))

    def nearest_passable(self, rc: Tuple[int, int], max_radius: float = 1.0) -> Optional[Tuple[int, int]]:
        """The passable cell nearest ``rc`` within ``max_radius`` m (``rc`` itself if passable)."""
        if self.inside(rc) and not self.lethal[rc]:
            return rc
        n = int(math.ceil(max_radius / self.resolution))
        r0, c0 = rc
        rr, cc = np.mgrid[r0 - n:r0 + n + 1, c0 - n:c0 + n + 1]
        ok = (rr >= 0) & (rr < self.shape[0]) & (cc >= 0) & (cc < self.shape[1])
        rr, cc = rr[ok], cc[ok]
        good = ~self.lethal[rr, cc] & (self.cls[rr, cc] != OCCUPIED)
        if not good.any():
            return None
        d = np.hypot(rr[good] - r0, cc[good] - c0)
        k = int(np.argmin(d))
        if d[k] * self.resolution > max_radius:
            return None
        return int(rr[good][k]), int(cc[good][k])


class GlobalPlanner:
    """Dijkstra from the goal on the :class:`CostMap` of the latest map.

    :meth:`set_map` takes a new map (values as nav_msgs/OccupancyGrid), :meth:`set_goal`
    a goal; :meth:`path` is the path (N, 2) from a position to the goal, or None when
    there is none. Blocked marks (:meth:`block`) survive new maps for ``blocked_time``.
    The planning grid covers the map, ``extent`` (the mission's bounds: xmin, ymin,
    xmax, ymax) and the goal (:func:`pad_map`: unknown where the map has not reached)."""

    #: m of unknown kept around a goal beyond the map and the extent
    GOAL_PAD = 1.0

    def __init__(self, params: PlannerParams = None, extent: Optional[Sequence[float]] = None):
        self.p = params or PlannerParams()
        self.extent = None if extent is None else tuple(float(v) for v in extent)
        self._raw = None                 # the last map as given: (data, resolution, origin)
        self.costmap: Optional[CostMap] = None
        self.goal: Optional[Tuple[float, float]] = None
        self._dist = None
        self._pred = None
        self._goal_cell = None
        self._blocks: List[Tuple[float, float, float, float]] = []   # x, y, radius, t_until
        self.plans = 0                   # Dijkstra runs (for the bench)
        self.t = 0.0

    @property
    def has_map(self) -> bool:
        return self.costmap is not None

    def set_map(self, data: np.ndarray, resolution: float, origin: Sequence[float],
                t: float = 0.0, path: Optional[np.ndarray] = None) -> bool:
        """A new map at sim time ``t``. Replans when there is no plan, when the grid
        changed size, or when ``path`` (the one being followed) now crosses a lethal
        cell; True when it replanned."""
        self.t = float(t)
        old = self.costmap
        self._raw = (np.asarray(data), float(resolution), (float(origin[0]), float(origin[1])))
        self._build()
        need = (self._dist is None or old is None or old.shape != self.costmap.shape
                or old.origin != self.costmap.origin)
        if not need and path is not None and len(path):
            rc = [self.costmap.cell(px, py) for px, py in path]
            need = any(self.costmap.inside(c) and self.costmap.lethal[c] for c in rc)
        if need and self.goal is not None:
            self._plan()
            return True
        return False

    def _build(self) -> None:
        """The CostMap of the last map, padded to the extent and the goal, blocks marked."""
        data, res, origin = self._raw
        ext = self.extent
        if self.goal is not None:
            gx, gy = self.goal
            d = self.GOAL_PAD
            goal_box = (gx - d, gy - d, gx + d, gy + d)
            ext = goal_box if ext is None else (min(ext[0], goal_box[0]), min(ext[1], goal_box[1]),
                                                max(ext[2], goal_box[2]), max(ext[3], goal_box[3]))
        f = max(1, int(round(self.p.plan_resolution / res)))
        data, origin = pad_map(data, res, origin, ext, f)
        self.costmap = CostMap(data, res, origin, self.p)
        self._blocks = [b for b in self._blocks if b[3] > self.t]
        for bx, by, br, _ in self._blocks:
            self._mark(bx, by, br)
        if self._blocks:
            self.costmap.update_costs()

    def _mark(self, x, y, r):
        self.costmap.mark_blocked(x, y, r, update=False)

    def set_goal(self, goal: Optional[Sequence[float]]) -> None:
        """The goal (x, y) in the map frame, or None; plans at once when a map is there
        (the grid grown first when the goal lies beyond it)."""
        self.goal = None if goal is None else (float(goal[0]), float(goal[1]))
        self._dist = self._pred = None
        if self.goal is not None and self.costmap is not None:
            if not self.costmap.inside(self.costmap.cell(*self.goal)):
                self._build()
            self._plan()

    def block(self, x: float, y: float, t: float, radius: Optional[float] = None) -> None:
        """Marks a disc at (x, y) blocked until ``t + blocked_time`` and replans."""
        r = self.p.blocked_radius if radius is None else radius
        self._blocks.append((float(x), float(y), float(r), float(t) + self.p.blocked_time))
        if self.costmap is not None:
            self._mark(x, y, r)
            self.costmap.update_costs()
            if self.goal is not None:
                self._plan()

    def _plan(self) -> None:
        cm = self.costmap
        gc = cm.nearest_passable(cm.cell(*self.goal), 1.0)
        self._goal_cell = gc
        self.plans += 1
        if gc is None:
            self._dist = np.full(cm.shape, np.inf)
            self._pred = None
            return
        g = cm.graph()
        src = gc[0] * cm.shape[1] + gc[1]
        d, pred = dijkstra(g, directed=True, indices=src, return_predecessors=True)
        self._dist = d.reshape(cm.shape)
        self._pred = pred

    def cost_to_goal(self, x: float, y: float) -> float:
        """The path cost (weighted m) from (x, y) to the goal; inf when unreachable."""
        if self._dist is None:
            return math.inf
        rc = self.costmap.nearest_passable(self.costmap.cell(x, y), 0.6)
        return math.inf if rc is None else float(self._dist[rc])

    def path(self, x: float, y: float) -> Optional[np.ndarray]:
        """Cell centres (N, 2) from the passable cell nearest (x, y) to the goal (the
        goal itself last), or None when the goal cannot be reached."""
        if self._dist is None or self._pred is None:
            return None
        cm = self.costmap
        rc = cm.nearest_passable(cm.cell(x, y), 0.6)
        if rc is None or not math.isfinite(self._dist[rc]):
            return None
        w = cm.shape[1]
        i = rc[0] * w + rc[1]
        cells = [i]
        while self._pred[i] >= 0:
            i = int(self._pred[i])
            cells.append(i)
        cells = np.array(cells)
        pts = cm.centre(cells // w, cells % w)
        return np.vstack([pts, [self.reach_point]])

    @property
    def reach_point(self) -> Optional[Tuple[float, float]]:
        """Where the path ends: the goal, or, when the goal lies on an occupied or
        inflated cell (a reference point inside furniture), the nearest passable cell's
        centre (within 1 m); None without a plan."""
        if self._goal_cell is None or self.goal is None:
            return None
        if self.costmap.cell(*self.goal) == self._goal_cell:
            return self.goal
        c = self.costmap.centre(self._goal_cell[0], self._goal_cell[1])
        return float(c[0]), float(c[1])


def path_length(path: np.ndarray) -> float:
    """Length (m) of a polyline (N, 2)."""
    if path is None or len(path) < 2:
        return 0.0
    return float(hypot_xy(np.diff(path, axis=0)).sum())


def lookahead_point(path: np.ndarray, position: Sequence[float], lookahead: float) -> np.ndarray:
    """The point ``lookahead`` m along ``path`` from its point nearest ``position``
    (the path's end when it is shorter)."""
    p = np.asarray(path, float)
    i0 = int(np.argmin(np.hypot(p[:, 0] - position[0], p[:, 1] - position[1])))
    p = p[i0:]
    if len(p) == 1:
        return p[0].copy()
    seg = hypot_xy(np.diff(p, axis=0))
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if cum[-1] <= lookahead:
        return p[-1].copy()
    k = int(np.searchsorted(cum, lookahead)) - 1
    f = (lookahead - cum[k]) / max(seg[k], 1e-9)
    return p[k] + f * (p[k + 1] - p[k])


def path_clearance(costmap: CostMap, path: np.ndarray, position: Sequence[float],
                   distance: float) -> float:
    """The smallest clearance (m to an occupied cell) along the next ``distance`` m of ``path``."""
    p = np.asarray(path, float)
    i0 = int(np.argmin(np.hypot(p[:, 0] - position[0], p[:, 1] - position[1])))
    p = p[i0:]
    cum = np.concatenate([[0.0], np.cumsum(hypot_xy(np.diff(p, axis=0)))])
    p = p[cum <= distance]
    rows = np.floor((p[:, 1] - costmap.origin[1]) / costmap.resolution).astype(int)
    cols = np.floor((p[:, 0] - costmap.origin[0]) / costmap.resolution).astype(int)
    ok = (rows >= 0) & (rows < costmap.shape[0]) & (cols >= 0) & (cols < costmap.shape[1])
    if not ok.any():
        return math.inf
    return float(costmap.clearance[rows[ok], cols[ok]].min())


@dataclass
class Frontier:
    """A frontier: connected free cells next to unknown ones; ``point`` is where to drive."""
    point: Tuple[float, float]
    size: int                # cells
    cost: float              # path cost from the robot (weighted m)


def find_frontiers(costmap: CostMap, position: Sequence[float],
                   bounds: Optional[Sequence[float]] = None, min_size: int = 3,
                   exclude: Sequence[Sequence[float]] = (), exclude_radius: float = 0.6
                   ) -> List[Frontier]:
    """Reachable frontiers inside ``bounds`` (xmin, ymin, xmax, ymax), nearest first.

    A frontier cell is a passable free cell with an unknown 4-neighbour (explore_lite);
    8-connected frontier cells form one frontier, kept when it has ``min_size`` cells.
    Its goal point is its cell the robot reaches most cheaply (Dijkstra from the
    robot), so "nearest" is along the path, not straight. Frontiers whose point lies
    within ``exclude_radius`` of a point of ``exclude`` (visited or failed) are left out."""
    cm = costmap
    free = (cm.cls == FREE) & ~cm.lethal
    unk = cm.cls == UNKNOWN
    nb = np.zeros_like(unk)
    nb[1:, :] |= unk[:-1, :]
    nb[:-1, :] |= unk[1:, :]
    nb[:, 1:] |= unk[:, :-1]
    nb[:, :-1] |= unk[:, 1:]
    front = free & nb
    if bounds is not None:
        h, w = cm.shape
        xy = cm.centre(*np.mgrid[0:h, 0:w])
        inb = ((xy[..., 0] >= bounds[0]) & (xy[..., 0] <= bounds[2])
               & (xy[..., 1] >= bounds[1]) & (xy[..., 1] <= bounds[3]))
        front &= inb
    if not front.any():
        return []
    rc = cm.nearest_passable(cm.cell(position[0], position[1]), 0.6)
    if rc is None:
        return []
    d = dijkstra(cm.graph(), directed=True, indices=rc[0] * cm.shape[1] + rc[1]).reshape(cm.shape)
    labels, n = ndimage.label(front, structure=np.ones((3, 3)))
    out = []
    for k in range(1, n + 1):
        rr, cc = np.nonzero(labels == k)
        if len(rr) < min_size:
            continue
        dk = d[rr, cc]
        if not np.isfinite(dk).any():
            continue
        j = int(np.argmin(dk))
        pt = cm.centre(rr[j], cc[j])
        if any(math.hypot(pt[0] - e[0], pt[1] - e[1]) < exclude_radius for e in exclude):
            continue
        out.append(Frontier((float(pt[0]), float(pt[1])), int(len(rr)), float(dk[j])))
    out.sort(key=lambda f: f.cost)
    return out
