"""Measures the SLAM against the world's ground truth: map agreement and pose errors.

Map agreement (:func:`map_agreement`) compares an occupancy grid (a
nav_msgs/OccupancyGrid's content: -1 unknown, 0..100 occupancy, row 0 at the
origin's y) with the true occupancy of the world rasterized on the same cells at
the laser's height (so a box lower than the laser plane is not a wall to it):

* ``known`` K: cells the map marks free or occupied (value >= 0);
* ``area seen`` A: K plus a one-cell rim around it (8-neighbourhood). The laser
  sees a wall from its free side, so a wall cell next to a cell the map knows was
  in view even when the map never marked the wall cell itself (it is then a miss);
* ``occupied`` O: cells with value >= ``occupied_threshold`` (50: the published
  100s; map_saver's 65 gives the same on a gmapping map);
* ``true surface`` S: true solid cells with at least one 4-neighbour that is not
  solid (the faces a laser can hit), inside A.

precision = |O within ``tolerance`` cells of a true solid cell| / |O|: how much of
what the map calls occupied is a real wall; recall = |S within ``tolerance`` cells
of an O cell| / |S|: how much of the wall surface in view the map found. The
tolerance is a Chebyshev distance (one cell: the 8 neighbours). An empty map has
precision 1 by convention (nothing wrong claimed) and, with nothing in view,
recall 1; the counts say when that happened.

Pose errors: :func:`pose_error`, and :func:`trajectory_errors` which interpolates
an estimated trajectory at the ground truth's stamps (or the reverse).
"""
import math
from dataclasses import asdict, dataclass

import numpy as np

from ..common.world import rasterize

__all__ = ['LASER_HEIGHT', 'MapAgreement', 'dilate', 'truth_grid', 'map_agreement',
           'pose_error', 'interpolate_poses', 'trajectory_errors']

LASER_HEIGHT = 0.1505     # m: the laser's plane above the floor (urdf/my_robot.urdf)


@dataclass
class MapAgreement:
    """Precision / recall of a map's occupied cells against the true walls, and counts."""
    precision: float
    recall: float
    occupied: int          # |O|
    occupied_near_truth: int
    surface: int           # |S|: true wall-surface cells in the area seen
    surface_found: int
    known: int             # |K|
    seen: int              # |A|

    def as_dict(self):
        return asdict(self)

    def __str__(self):
        return ('precision %.3f (%d/%d occupied cells within tolerance), recall %.3f '
                '(%d/%d wall-surface cells found), %d cells known'
                % (self.precision, self.occupied_near_truth, self.occupied, self.recall,
                   self.surface_found, self.surface, self.known))


def dilate(mask, radius=1):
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


def truth_grid(world, resolution, origin, shape, height=LASER_HEIGHT):
    """The world's true occupancy on a map's cells, at the laser's ``height``."""
    return rasterize(world, resolution, origin, shape, height=height)


def _surface(solid):
    """Solid cells with a 4-neighbour that is not solid (cells off the grid count as free)."""
    pad = np.pad(solid, 1, constant_values=False)
    inner = (pad[:-2, 1:-1] & pad[2:, 1:-1] & pad[1:-1, :-2] & pad[1:-1, 2:])
    return solid & ~inner


def map_agreement(data, resolution, origin, world, height=LASER_HEIGHT, tolerance=1,
                  occupied_threshold=50, truth=None):
    """Precision and recall of ``data``'s occupied cells against the world (module doc).

    ``data`` (rows, cols) int grid, ``origin`` (x, y) of its cell (0, 0) corner in the
    world frame (the map frame is the world frame). ``truth`` may pass a precomputed
    :func:`truth_grid` of the same shape."""
    data = np.asarray(data)
    if data.ndim != 2:
        raise ValueError('map data must be 2-D (rows, cols), got shape %s' % (data.shape,))
    if truth is None:
        truth = truth_grid(world, resolution, origin, data.shape, height)
    elif truth.shape != data.shape:
        raise ValueError('truth grid %s and map %s differ in shape' % (truth.shape, data.shape))
    known = data >= 0
    occupied = data >= occupied_threshold
    seen = dilate(known, 1)
    surface = _surface(truth) & seen
    near_truth = occupied & dilate(truth, tolerance)
    found = surface & dilate(occupied, tolerance)
    n_occ, n_sur = int(occupied.sum()), int(surface.sum())
    return MapAgreement(
        precision=float(near_truth.sum()) / n_occ if n_occ else 1.0,
        recall=float(found.sum()) / n_sur if n_sur else 1.0,
        occupied=n_occ, occupied_near_truth=int(near_truth.sum()),
        surface=n_sur, surface_found=int(found.sum()),
        known=int(known.sum()), seen=int(seen.sum()))


def pose_error(estimate, truth):
    """(position error m, absolute heading error rad) between two (x, y, theta) poses."""
    e = np.asarray(estimate, dtype=float)
    t = np.asarray(truth, dtype=float)
    dth = (e[..., 2] - t[..., 2] + math.pi) % (2 * math.pi) - math.pi
    return np.hypot(e[..., 0] - t[..., 0], e[..., 1] - t[..., 1]), np.abs(dth)


def interpolate_poses(t_query, t, poses):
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


def trajectory_errors(t_est, est, t_true, true):
    """Position and heading errors of ``est`` at its own stamps, the truth interpolated.

    Returns (position errors (N,) m, heading errors (N,) rad); estimate stamps outside
    the truth's time span are left out."""
    t_est = np.asarray(t_est, dtype=float)
    t_true = np.asarray(t_true, dtype=float)
    inside = (t_est >= t_true[0]) & (t_est <= t_true[-1])
    ref = interpolate_poses(t_est[inside], t_true, true)
    return pose_error(np.asarray(est, dtype=float).reshape(-1, 3)[inside], ref)
