"""Measures the SLAM against the world's ground truth: map agreement and pose errors.

Map agreement (:func:`map_agreement`) compares an occupancy grid (a
nav_msgs/OccupancyGrid's content: -1 unknown, 0..100 occupancy, row 0 at the
origin's y) with the true occupancy of the world rasterized on the same cells at
the laser's height (so a box lower than the laser plane is not a wall to it):

* ``known`` K: cells the map marks free or occupied (value >= 0);
* ``occupied`` O: cells with value >= ``occupied_threshold`` (50: the published
  100s; map_saver's 65 gives the same on a gmapping map);
* ``true surface`` S: true solid cells with at least one 4-neighbour that is not
  solid (the faces a laser can hit) that a laser on the robot's true ``path`` had
  in view (:func:`visible_surface`: rays of the laser's range cast from points
  along the path), or, with no path given, every such cell of the grid.

precision = |O within ``tolerance`` cells of a true solid cell| / |O|: how much of
what the map calls occupied is a real wall; recall = |S within ``tolerance`` cells
of an O cell| / |S|: how much of the wall surface the robot could see the map found.
S does not depend on the map, so a map that covers one room of four scores the
recall of what it left out (an earlier version counted S only where the map was
known, and a one-room map scored ~1). The tolerance is a Chebyshev distance (one
cell: the 8 neighbours). An empty map has precision 1 by convention (nothing wrong
claimed).

Coverage (:func:`room_coverage`): the share of a room's true free cells the map
knows as free, so a test can ask that every room the robot explored is mapped.

Pose errors: :func:`pose_error`, and :func:`trajectory_errors` which interpolates
an estimated trajectory at the ground truth's stamps (or the reverse).
:func:`relative_pose_error` is the relative pose error of Kuemmerle et al. ("On
measuring the accuracy of SLAM algorithms", Autonomous Robots 2009): the error of
the motion between poses ``lag`` steps apart, which no global alignment hides and
which tells an estimate whose every step is a little wrong (the error grows with
the lag) from one that jitters about a consistent map (it does not).
"""
import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np
from numpy.typing import ArrayLike

from ..common.geometry import relative
from ..common.reproducible import hypot_xy
from ..common.robot_model import load_robot_model
from ..common.world import Room, World, rasterize

__all__ = ['laser_height', 'MapAgreement', 'dilate', 'truth_grid', 'visible_surface',
           'map_agreement', 'room_coverage', 'pose_error', 'interpolate_poses',
           'trajectory_errors', 'relative_pose_error']


def laser_height() -> float:
    """Height (m) of the laser's scan plane above the floor, from the URDF."""
    return load_robot_model().height('laser')


@dataclass
class MapAgreement:
    """Precision / recall of a map's occupied cells against the true walls, and counts."""
    precision: float
    recall: float
    occupied: int          # |O|
    occupied_near_truth: int
    surface: int           # |S|: true wall-surface cells in view of the path (or all)
    surface_found: int
    known: int             # |K|

    def __str__(self):
        return ('precision %.3f (%d/%d occupied cells within tolerance), recall %.3f '
                '(%d/%d wall-surface cells found), %d cells known'
                % (self.precision, self.occupied_near_truth, self.occupied, self.recall,
                   self.surface_found, self.surface, self.known))


def dilate(mask: ArrayLike, radius: int = 1) -> np.ndarray:
    """Boolean dilation by a (2 radius + 1)^2 square (Chebyshev distance <= radius)."""
    mask = np.asarray(mask, bool)
    r = int(radius)
    if r <= 0:
        return mask.copy()
    rows, cols = mask.shape
    pad = np.pad(mask, r)
    out = np.zeros_like(mask)
    for dy in range(2 * r + 1):
        for dx in range(2 * r + 1):
            out |= pad[dy:dy + rows, dx:dx + cols]
    return out


def truth_grid(world: World, resolution: float, origin: Sequence[float], shape: Tuple[int, int],
               height: Optional[float] = None) -> np.ndarray:
    """The world's true occupancy on a map's cells, at the laser's ``height`` (m; None:
    the URDF's laser height)."""
    return rasterize(world, resolution, origin, shape,
                     height=laser_height() if height is None else height)


def _surface(solid):
    """Solid cells with a 4-neighbour that is not solid (cells off the grid count as free)."""
    pad = np.pad(solid, 1, constant_values=False)
    inner = (pad[:-2, 1:-1] & pad[2:, 1:-1] & pad[1:-1, :-2] & pad[1:-1, 2:])
    return solid & ~inner


def _path_samples(path_xy, spacing: float) -> np.ndarray:
    """Points along the polyline ``path_xy`` (N, 2), one every ``spacing`` m of travel
    and both ends."""
    p = np.asarray(path_xy, dtype=float).reshape(-1, 2)
    if len(p) < 2:
        return p
    travel = np.concatenate([[0.0], np.cumsum(hypot_xy(np.diff(p, axis=0)))])
    keep = np.unique(np.searchsorted(travel, np.arange(0.0, travel[-1], spacing)))
    return np.vstack([p[keep], p[-1:]])


def visible_surface(world: World, resolution: float, origin: Sequence[float],
                    shape: Tuple[int, int], path_xy: ArrayLike, max_range: float = 4.0,
                    height: Optional[float] = None, rays: int = 360,
                    spacing: float = 0.25) -> np.ndarray:
    """True wall-surface cells a laser of ``max_range`` m at ``height`` (None: the
    URDF's) saw from the robot's true path: ``rays`` exact rays cast from a point every
    ``spacing`` m of ``path_xy`` (world frame), the cells their hits fall in."""
    h = laser_height() if height is None else height
    truth = rasterize(world, resolution, origin, shape, height=h)
    surface = _surface(truth)
    hit = np.zeros(shape, bool)
    angles = np.linspace(-math.pi, math.pi, rays, endpoint=False)
    c, s = np.cos(angles), np.sin(angles)
    ox, oy = origin
    for x, y in _path_samples(path_xy, spacing):
        r = world.raycast(x, y, angles, max_range, height=h)
        ok = np.isfinite(r)
        # a hit lies on a solid's face: half a cell further along the ray is inside it
        d = r[ok] + 0.5 * resolution
        col = np.floor((x + d * c[ok] - ox) / resolution).astype(np.int64)
        row = np.floor((y + d * s[ok] - oy) / resolution).astype(np.int64)
        inside = (row >= 0) & (row < shape[0]) & (col >= 0) & (col < shape[1])
        hit[row[inside], col[inside]] = True
    return surface & dilate(hit, 1)


def map_agreement(data: ArrayLike, resolution: float, origin: Sequence[float], world: World,
                  path_xy: Optional[ArrayLike] = None,
                  height: Optional[float] = None, tolerance: int = 1,
                  occupied_threshold: int = 50, truth: Optional[np.ndarray] = None,
                  visible: Optional[np.ndarray] = None,
                  max_range: float = 4.0) -> MapAgreement:
    """Precision and recall of ``data``'s occupied cells against the world (module doc).

    ``data`` (rows, cols) int grid, ``origin`` (x, y) of its cell (0, 0) corner in the
    world frame (the map frame is the world frame). Recall counts the true surface in
    view of ``path_xy`` (the robot's true positions, N x 2; None: all of it) within
    ``max_range`` m. ``truth`` and ``visible`` may pass a precomputed
    :func:`truth_grid` and :func:`visible_surface` of the same shape."""
    data = np.asarray(data)
    if data.ndim != 2:
        raise ValueError('map data must be 2-D (rows, cols), got shape %s' % (data.shape,))
    if truth is None:
        truth = truth_grid(world, resolution, origin, data.shape, height)
    elif truth.shape != data.shape:
        raise ValueError('truth grid %s and map %s differ in shape' % (truth.shape, data.shape))
    if visible is None:
        visible = _surface(truth) if path_xy is None else visible_surface(
            world, resolution, origin, data.shape, path_xy, max_range, height)
    elif visible.shape != data.shape:
        raise ValueError('visible grid %s and map %s differ in shape' % (visible.shape, data.shape))
    known = data >= 0
    occupied = data >= occupied_threshold
    surface = visible & truth
    near_truth = occupied & dilate(truth, tolerance)
    found = surface & dilate(occupied, tolerance)
    n_occ, n_sur = int(occupied.sum()), int(surface.sum())
    return MapAgreement(
        precision=float(near_truth.sum()) / n_occ if n_occ else 1.0,
        recall=float(found.sum()) / n_sur if n_sur else 1.0,
        occupied=n_occ, occupied_near_truth=int(near_truth.sum()),
        surface=n_sur, surface_found=int(found.sum()), known=int(known.sum()))


def room_coverage(data: ArrayLike, resolution: float, origin: Sequence[float], world: World,
                  room: Room,
                  height: Optional[float] = None, free_threshold: int = 25,
                  truth: Optional[np.ndarray] = None) -> float:
    """Share of the true free cells inside ``room``'s bounds (a world Room) that the
    map knows as free (0 <= value < ``free_threshold``); the cells next to a solid
    are left out (a wall's own cell boundary is not a coverage question)."""
    data = np.asarray(data)
    if truth is None:
        truth = truth_grid(world, resolution, origin, data.shape, height)
    xmin, ymin, xmax, ymax = room.bounds
    c0 = max(0, int(math.ceil((xmin - origin[0]) / resolution)))
    c1 = min(data.shape[1], int(math.floor((xmax - origin[0]) / resolution)))
    r0 = max(0, int(math.ceil((ymin - origin[1]) / resolution)))
    r1 = min(data.shape[0], int(math.floor((ymax - origin[1]) / resolution)))
    if c1 <= c0 or r1 <= r0:
        return 0.0
    free_true = ~dilate(truth, 1)[r0:r1, c0:c1]
    d = data[r0:r1, c0:c1]
    known_free = (d >= 0) & (d < free_threshold)
    n = int(free_true.sum())
    return float((known_free & free_true).sum()) / n if n else 1.0


def pose_error(estimate: ArrayLike, truth: ArrayLike) -> Tuple[np.ndarray, np.ndarray]:
    """(position error m, absolute heading error rad) between two (x, y, theta) poses."""
    e = np.asarray(estimate, dtype=float)
    t = np.asarray(truth, dtype=float)
    dth = (e[..., 2] - t[..., 2] + math.pi) % (2 * math.pi) - math.pi
    return np.hypot(e[..., 0] - t[..., 0], e[..., 1] - t[..., 1]), np.abs(dth)


def interpolate_poses(t_query: ArrayLike, t: ArrayLike, poses: ArrayLike) -> np.ndarray:
    """Poses (N, 3) at times ``t_query``, linear between samples (heading unwrapped).

    Times outside [t[0], t[-1]] take the end poses. ``t`` must be increasing."""
    t = np.asarray(t, dtype=float)
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    if len(t) != len(poses) or len(t) == 0:
        raise ValueError('need as many stamps as poses, and at least one')
    if np.any(np.diff(t) < 0):
        raise ValueError('stamps must be increasing')
    tq = np.asarray(t_query, dtype=float)
    th = np.unwrap(poses[:, 2])
    out = np.stack([np.interp(tq, t, poses[:, 0]), np.interp(tq, t, poses[:, 1]),
                    np.interp(tq, t, th)], axis=-1)
    out[..., 2] = (out[..., 2] + math.pi) % (2 * math.pi) - math.pi
    return out


def trajectory_errors(t_est: ArrayLike, est: ArrayLike, t_true: ArrayLike,
                      true: ArrayLike) -> Tuple[np.ndarray, np.ndarray]:
    """Position and heading errors of ``est`` at its own stamps, the truth interpolated.

    Returns (position errors (N,) m, heading errors (N,) rad); estimate stamps outside
    the truth's time span are left out."""
    t_est = np.asarray(t_est, dtype=float)
    t_true = np.asarray(t_true, dtype=float)
    inside = (t_est >= t_true[0]) & (t_est <= t_true[-1])
    ref = interpolate_poses(t_est[inside], t_true, true)
    return pose_error(np.asarray(est, dtype=float).reshape(-1, 3)[inside], ref)


def relative_pose_error(est: ArrayLike, ref: ArrayLike, lag: int = 1) -> Tuple[np.ndarray, np.ndarray]:
    """(translation error m, absolute heading error rad) per pair (t, t + lag) of the
    motion from pose t to pose t + lag, ``est`` against ``ref`` (both (N, 3), row t
    the same instant): the size of (ref_t^-1 ref_t+lag)^-1 (est_t^-1 est_t+lag).
    Invariant to any rigid transform of either trajectory."""
    e = np.asarray(est, dtype=float).reshape(-1, 3)
    r = np.asarray(ref, dtype=float).reshape(-1, 3)
    if len(e) != len(r):
        raise ValueError('need one reference pose per estimated pose, got %d and %d'
                         % (len(r), len(e)))
    if lag < 1:
        raise ValueError('lag must be at least 1, got %r' % lag)
    if len(e) <= lag:
        return np.zeros(0), np.zeros(0)
    # both motions in the frame of their start; a rotation keeps the translation's norm
    return pose_error(relative(e[:-lag], e[lag:]), relative(r[:-lag], r[lag:]))
