"""A laser scan turned into what the filter needs: end points and free-space samples.

Beam handling (ranges r in metres, REP 117 conventions):

* NaN, -inf, finite readings below range_min or above range_max: ignored.
* range_min <= r <= maxUrange: matched by the scan matcher, free space up to r,
  a hit in the end cell (gmapping's "usable range").
* maxUrange < r <= maxRange: free space up to maxUrange, no hit, not matched.
* r > maxRange (finite): dropped, as in gmapping.
* +inf (no return): free space up to min(range_max, maxUrange, maxRange), no hit,
  not matched. slam_gmapping drops these beams, so a laser that reports inf never
  clears free space (the original project's complaint); ``clear_no_return=False``
  restores that behaviour.

Free space is sampled every ``delta`` metres along a beam from the laser, the last
sample half a cell before the beam's end; a cell hit by the scan gets no free
visit from it (grid.py). Near the laser, where neighbouring beams are closer than a
cell, only every m-th beam is sampled (m a power of two with m * s * dtheta <=
delta / 2 at distance s), except for each beam's last ``tail`` samples: the cells
seen free are the same (the kept beams are at most half a cell apart), each is
visited a few times per scan instead of once per beam (gmapping counts a visit
per beam: 360 a scan for the cell under a 360-beam laser), and a scan costs about
a fifth less to integrate.
"""
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = ['LaserGeometry', 'PreparedScan', 'prepare_scan']


class LaserGeometry:
    """The beams' origin and directions in the robot's base frame (fixed for a run)."""

    def __init__(self, angles, offset=(0.0, 0.0), rotation=None):
        """``angles`` of the beams in the laser frame; ``offset`` (x, y) of the laser
        in the base frame; ``rotation`` the 2 x 2 matrix taking laser-frame directions
        to the base frame (default: the identity; an upside-down laser has a
        reflection here)."""
        self.angles = np.asarray(angles, dtype=float)
        rot = np.eye(2) if rotation is None else np.asarray(rotation, dtype=float)
        d = np.stack([np.cos(self.angles), np.sin(self.angles)], 1)
        self.dirs = d @ rot.T
        self.offset = np.asarray(offset, dtype=float).reshape(2)

    @classmethod
    def from_pose(cls, angles: ArrayLike, x: float = 0.0, y: float = 0.0, yaw: float = 0.0,
                  upside_down: bool = False) -> 'LaserGeometry':
        """A laser at (x, y, yaw) in the base frame, optionally mounted upside down."""
        c, s = np.cos(yaw), np.sin(yaw)
        rot = np.array([[c, -s], [s, c]])
        if upside_down:
            rot = rot @ np.diag([1.0, -1.0])
        return cls(angles, (x, y), rot)

    @property
    def n_beams(self) -> int:
        return len(self.angles)

    @property
    def angular_step(self) -> float:
        """Mean angle (rad) between neighbouring beams; 0 for fewer than two."""
        if len(self.angles) < 2:
            return 0.0
        return float(abs(self.angles[-1] - self.angles[0]) / (len(self.angles) - 1))


@dataclass
class PreparedScan:
    """One scan in the base frame: matched end points, hits, free samples (metres)."""
    match_points: np.ndarray     # (M, 2) end points the scan matcher scores
    hit_points: np.ndarray       # (H, 2) end points marked occupied
    free_points: np.ndarray      # (F, 2) free-space samples
    hit_of_free: np.ndarray      # (F,) index into hit_points of the sample's beam, -1 for none
    outline: np.ndarray          # (K, 2) the laser and every beam's farthest point: their
                                 # hull holds all the samples
    n_valid: int                 # beams with a usable reading
    n_no_return: int             # beams with +inf
    match_dirs: np.ndarray = None  # (M, 2) unit direction of each matched beam (base frame)


def prepare_scan(ranges: ArrayLike, geometry: LaserGeometry, range_min: float,
                 range_max: float, max_range: float, max_urange: float, delta: float,
                 lskip: int = 0, clear_no_return: bool = True, tail: int = 2) -> PreparedScan:
    """Classifies the beams of ``ranges`` (see the module docstring) and samples them."""
    r = np.asarray(ranges, dtype=float)
    if r.shape != geometry.angles.shape:
        raise ValueError('scan has %d beams, the laser geometry %d'
                         % (r.size, geometry.n_beams))
    with np.errstate(invalid='ignore'):
        valid = np.isfinite(r) & (r >= range_min) & (r <= range_max) & (r <= max_range)
        hit = valid & (r <= max_urange)
        cropped = valid & ~hit
        no_return = np.isposinf(r) & bool(clear_no_return)
    idx = np.arange(r.size)
    match = hit & (idx % (int(lskip) + 1) == 0)
    o, d = geometry.offset, geometry.dirs
    match_points = o + d[match] * r[match, None]
    hit_points = o + d[hit] * r[hit, None]
    length = np.where(hit, r, 0.0)
    length = np.where(cropped, max_urange, length)
    length = np.where(no_return, min(range_max, max_urange, max_range), length)
    beams = np.flatnonzero(length > 0)
    hit_index = np.full(r.size, -1, np.int64)
    hit_index[hit] = np.arange(int(hit.sum()))
    if len(beams):
        k = int(np.ceil(length[beams].max() / delta)) + 1
        s = np.arange(k) * delta
        last = np.floor((length[beams] - 0.5 * delta) / delta)      # index of the last sample
        ok = np.arange(k)[None, :] <= last[:, None]
        step = geometry.angular_step
        if step > 0:
            with np.errstate(divide='ignore'):
                m = np.floor(np.log2(0.5 * delta / np.maximum(s * step, 1e-12)))
            m = 2 ** np.clip(m, 0, 16).astype(np.int64)               # beam stride at s
            near_end = np.arange(k)[None, :] > last[:, None] - tail
            ok &= (beams[:, None] % m[None, :] == 0) | near_end
        b, j = np.nonzero(ok)
        bb = beams[b]
        free_points = o + d[bb] * s[j, None]
        hit_of_free = hit_index[bb]
        ends = o + d[beams] * (np.maximum(last, 0) * delta)[:, None]
    else:
        free_points = np.zeros((0, 2))
        hit_of_free = np.zeros(0, np.int64)
        ends = np.zeros((0, 2))
    outline = np.vstack([o[None, :], ends, hit_points])
    return PreparedScan(match_points, hit_points, free_points, hit_of_free, outline,
                        int(valid.sum()), int(np.isposinf(r).sum()), d[match])
