"""What the camera has looked at: the wall and obstacle surfaces seen within reading range.

Laser frontiers end when the laser has mapped a room, but the laser reaches 4 m all
round while the camera reads a marker only in front of it and from nearer (the real
one from 2.4-3.9 m, the kinematic test camera 2.5 m): a room can be fully mapped and a
marker behind a crate never looked at. :class:`ViewCoverage` records the surface
points the laser hits inside the camera's field of view and within ``view_range``:
those the camera has looked at. :func:`view_goal` picks, among the surface cells of the
map inside a room that the camera has not looked at, the nearest reachable place from
which it can (within ``view_range``, a clear line of sight on the map). No ROS.
"""
import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np
from scipy import ndimage
from scipy.sparse.csgraph import dijkstra

from .global_planner import FREE, OCCUPIED, CostMap
from .potential_field import Scan

__all__ = ['ViewCoverage', 'ViewGoal', 'surface_cells', 'view_goal']


class ViewCoverage:
    """A sparse set of map cells (``resolution`` m) the camera has looked at."""

    def __init__(self, resolution: float = 0.1, view_range: float = 2.5, half_fov: float = 0.6):
        self.resolution = float(resolution)
        self.view_range = float(view_range)
        self.half_fov = float(half_fov)
        self.cells = set()

    def mark(self, pose: Sequence[float], scan: Scan) -> None:
        """Adds the laser returns of ``scan`` (robot at ``pose``) that the camera looks at."""
        r = scan.ranges
        a = scan.angles
        with np.errstate(invalid='ignore'):
            ok = np.isfinite(r) & (r <= self.view_range) & (np.abs(a) <= self.half_fov)
        if not ok.any():
            return
        lx, ly, yaw = scan.laser_pose(pose)
        x = lx + r[ok] * np.cos(yaw + a[ok])
        y = ly + r[ok] * np.sin(yaw + a[ok])
        ij = np.unique(np.stack([np.floor(x / self.resolution), np.floor(y / self.resolution)],
                                1).astype(np.int64), axis=0)
        self.cells.update(map(tuple, ij))

    def seen(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """True for the points whose cell or a neighbour of it was looked at."""
        i = np.floor(np.asarray(x) / self.resolution).astype(np.int64)
        j = np.floor(np.asarray(y) / self.resolution).astype(np.int64)
        out = np.zeros(i.shape, bool)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                out |= np.array([(a + di, b + dj) in self.cells for a, b in zip(i, j)], bool)
        return out


def surface_cells(costmap: CostMap, bounds: Sequence[float]) -> Tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of the occupied cells with a free 4-neighbour inside ``bounds`` (the
    surfaces facing into the room; the far side of its walls is left out)."""
    cm = costmap
    h, w = cm.shape
    xy = cm.centre(*np.mgrid[0:h, 0:w])
    inb = ((xy[..., 0] > bounds[0]) & (xy[..., 0] < bounds[2])
           & (xy[..., 1] > bounds[1]) & (xy[..., 1] < bounds[3]))
    free_in = (cm.cls == FREE) & inb
    nb = np.zeros_like(free_in)
    nb[1:, :] |= free_in[:-1, :]
    nb[:-1, :] |= free_in[1:, :]
    nb[:, 1:] |= free_in[:, :-1]
    nb[:, :-1] |= free_in[:, 1:]
    return np.nonzero((cm.cls == OCCUPIED) & nb)


def _line_of_sight(cm: CostMap, a: Sequence[float], b: Sequence[float]) -> bool:
    """True when no occupied cell lies between a and b (b's own surface excepted)."""
    d = math.hypot(b[0] - a[0], b[1] - a[1])
    n = max(2, int(d / (cm.resolution * 0.5)))
    f = np.linspace(0.0, 1.0, n)[:-1]
    f = f[f * d < d - 1.5 * cm.resolution]
    x = a[0] + f * (b[0] - a[0])
    y = a[1] + f * (b[1] - a[1])
    r = np.floor((y - cm.origin[1]) / cm.resolution).astype(int)
    c = np.floor((x - cm.origin[0]) / cm.resolution).astype(int)
    ok = (r >= 0) & (r < cm.shape[0]) & (c >= 0) & (c < cm.shape[1])
    return not np.any(cm.cls[r[ok], c[ok]] == OCCUPIED)


@dataclass
class ViewGoal:
    """Where to drive so the camera can look at ``target`` (a surface not looked at yet)."""
    point: Tuple[float, float]
    target: Tuple[float, float]
    cells: int               # surface cells of the target's cluster
    cost: float              # path cost from the robot (weighted m)


def view_goal(costmap: CostMap, coverage: ViewCoverage, position: Sequence[float],
              bounds: Sequence[float], exclude: Sequence[Sequence[float]] = (),
              exclude_radius: float = 0.6, min_cells: int = 3,
              distance: Tuple[float, float] = (0.8, 2.0)) -> Optional[ViewGoal]:
    """The nearest reachable viewpoint of a surface in ``bounds`` the camera has not looked
    at: a passable free cell in the bounds ``distance`` (min, max m) from a cell of the
    surface's cluster (>= ``min_cells``), with a clear line of sight; viewpoints within
    ``exclude_radius`` of ``exclude`` (tried already) are left out. None when none is left."""
    cm = costmap
    rr, cc = surface_cells(cm, bounds)
    if len(rr) == 0:
        return None
    pts = cm.centre(rr, cc)
    todo = ~coverage.seen(pts[:, 0], pts[:, 1])
    if todo.sum() < min_cells:
        return None
    mask = np.zeros(cm.shape, bool)
    mask[rr[todo], cc[todo]] = True
    labels, n = ndimage.label(mask, structure=np.ones((3, 3)))
    start = cm.nearest_passable(cm.cell(position[0], position[1]), 0.6)
    if start is None:
        return None
    dist = dijkstra(cm.graph(), directed=True,
                    indices=start[0] * cm.shape[1] + start[1]).reshape(cm.shape)
    h, w = cm.shape
    xy = cm.centre(*np.mgrid[0:h, 0:w])
    cand = ((cm.cls == FREE) & ~cm.lethal & np.isfinite(dist)
            & (xy[..., 0] > bounds[0]) & (xy[..., 0] < bounds[2])
            & (xy[..., 1] > bounds[1]) & (xy[..., 1] < bounds[3]))
    cr, ccol = np.nonzero(cand)
    if len(cr) == 0:
        return None
    cxy = xy[cr, ccol]
    order = np.argsort(dist[cr, ccol])
    cxy, ccost = cxy[order], dist[cr, ccol][order]
    best = None
    for k in range(1, n + 1):
        tr, tc = np.nonzero(labels == k)
        if len(tr) < min_cells:
            continue
        t = cm.centre(tr, tc)
        tgt = t[len(t) // 2]
        d = np.hypot(cxy[:, 0] - tgt[0], cxy[:, 1] - tgt[1])
        ok = (d >= distance[0]) & (d <= distance[1])
        for i in np.flatnonzero(ok):
            if best is not None and ccost[i] >= best.cost:
                break
            p = cxy[i]
            if any(math.hypot(p[0] - e[0], p[1] - e[1]) < exclude_radius for e in exclude):
                continue
            if _line_of_sight(cm, p, tgt):
                best = ViewGoal((float(p[0]), float(p[1])), (float(tgt[0]), float(tgt[1])),
                                int(len(tr)), float(ccost[i]))
                break
    return best
