"""The Rao-Blackwellized particle filter: gmapping's GridSlamProcessor, in numpy.

Each particle is a pose (x, y, theta of base_link in the map frame), a log weight
and an occupancy grid (in :class:`~.grid.TiledGrids`, shared copy-on-write). Per
laser scan (:meth:`GridSlamProcessor.process_scan`), as gmapping does:

1. move every particle with the motion model (motion_model.py), on this scan's
   odometry increment, with a fresh noise draw (gmapping does so at every scan);
   accumulate the odometry travel since the last integrated scan; unless it exceeds
   linearUpdate (m) or angularUpdate (rad), or temporalUpdate (s) passed, stop here;
2. take the particles' poses moved by the scans since the last integrated one;
3. improved proposal: scan-match each particle's pose against its own map
   (matcher.py: gmapping's hill climbing, then a few least-squares steps); a match
   scoring below minimumScore keeps the odometry pose;
4. weight: add the match log-likelihood to each particle's log weight;
5. normalise with gmapping's gain 1 / (ogain N) and resample (low variance) when
   Neff < resampleThreshold N;
6. integrate the scan into every particle's map at its pose: as slam_gmapping runs
   gmapping (generateMap false), the end points only (hits and their mean points,
   no free space: grid.TiledGrids.integrate_hits); the extension
   ``particle_free_space`` counts free-space visits there too (the former way).

The published map is, as slam_gmapping's updateMap, the best particle's whole
trajectory with every scan it integrated ray-cast into a fresh grid (free space and
hits), extended scan by scan while the best trajectory only grows
(:meth:`GridSlamProcessor.occupancy_grid`); with ``particle_free_space`` it is the
best particle's own map.

The first scan initialises every particle at the odometry pose (so the map frame
is the odometry frame at start) and is integrated without matching. The map of the
best particle (largest log-likelihood accumulated over its whole history, as
gmapping's weightSum) is the one published.
"""
import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike

from ..common.geometry import compose, inverse, relative
from .grid import TiledGrids
from .matcher import ScanMatcher
from .motion_model import MotionModel
from .params import GMappingParams
from .resampling import neff, normalize_log_weights, systematic_resample, weight_entropy
from .scan import LaserGeometry, prepare_scan

__all__ = ['GridSlamProcessor', 'OccupancyMap', 'map_from_trajectory']

FULLNESS_THRESHOLD = 0.1     # gmapping's matcher: a cell is occupied when hits/visits > 0.1


@dataclass
class OccupancyMap:
    """A nav_msgs/OccupancyGrid's content: row-major, row 0 at origin y; -1 unknown."""
    data: np.ndarray          # (rows, cols) int8: -1 unknown, 0 free, 100 occupied
    resolution: float         # m per cell
    origin: tuple             # map-frame (x, y) of the lower-left corner of cell (0, 0)

    @property
    def shape(self) -> tuple:
        return self.data.shape


class GridSlamProcessor:
    """gmapping's filter: feed it scans with their odometry poses, read poses and maps."""

    def __init__(self, params: Optional[GMappingParams] = None,
                 seed: Optional[int] = None) -> None:
        self.params = (params or GMappingParams()).validate()
        self.rng = np.random.default_rng(seed)
        pr = self.params
        self.motion = MotionModel(pr.srr, pr.srt, pr.str, pr.stt)
        self.n = pr.particles
        self.geometry = None
        self.reset()

    # ------------------------------------------------------------ set-up
    def reset(self) -> None:
        """Forgets everything: the next scan starts a new map."""
        pr = self.params
        self.grids = TiledGrids(self.n, pr.delta, pr.xmin, pr.ymin, pr.xmax, pr.ymax)
        self.matcher = ScanMatcher(self.grids, pr.sigma, pr.lsigma, pr.lstep, pr.astep,
                                   pr.iterations, icp_iterations=pr.icp_iterations,
                                   prior_xy=pr.odom_prior_xy, prior_theta=pr.odom_prior_theta,
                                   fullness=FULLNESS_THRESHOLD, kernel=pr.kernelSize,
                                   free_cell_test=pr.free_cell_test,
                                   exact_score=pr.exact_score)
        self.poses = np.zeros((self.n, 3))
        self.log_weights = np.zeros(self.n)
        self.weight_sum = np.zeros(self.n)
        self.count = 0                 # scans integrated
        self.resamples = 0
        self.matched_last = 0          # particles whose match passed minimumScore last time
        self.last_scores = np.zeros(self.n)
        self.neff = float(self.n)
        self.last_odom = None          # odometry pose of the last scan seen
        self.drawn = None              # the particles moved by every scan since the last update
        self.update_odom = None        # odometry pose of the last integrated scan
        self.last_update_time = None
        self.linear_distance = 0.0
        self.angular_distance = 0.0
        self.dropped_points = 0
        # every particle's pose at each integrated scan and its parent at the scan
        # before (gmapping's trajectory tree, kept as arrays): the best particle's
        # whole trajectory is read back through the parents
        self.history_stamps = []
        self.history_poses = []
        self.history_parents = []
        # whether each particle's pose at each integrated scan is its scan match's
        # (the match scored above minimumScore) or the motion model's draw alone
        self.history_matched = []
        self.history_ranges = []       # each integrated scan's ranges, for the map
        self._map_cache = None         # (grid, poses it holds) of the published map
        self.timing = {}               # CPU seconds of each step of the last integrated scan

    def configure_laser(self, geometry: LaserGeometry, range_min: float,
                        range_max: float) -> None:
        """Sets the laser's beams and limits; maxRange / maxUrange default from range_max."""
        if not isinstance(geometry, LaserGeometry):
            raise TypeError('geometry must be a LaserGeometry')
        if not (math.isfinite(range_min) and math.isfinite(range_max)
                and 0 <= range_min < range_max):
            raise ValueError('laser range limits must be finite with 0 <= range_min < range_max,'
                             ' got %r, %r' % (range_min, range_max))
        self.geometry = geometry
        self.range_min = float(range_min)
        self.range_max = float(range_max)
        pr = self.params
        # slam_gmapping: maxRange = range_max - 0.01 and maxUrange = maxRange when unset
        self.max_range = pr.maxRange if pr.maxRange is not None else self.range_max - 0.01
        self.max_urange = pr.maxUrange if pr.maxUrange is not None else self.max_range

    # ------------------------------------------------------------ the filter
    def process_scan(self, ranges: ArrayLike, odom_pose: ArrayLike, stamp: float = 0.0) -> bool:
        """Feeds one scan taken at odometry pose ``odom_pose`` (x, y, theta of the base).

        Returns True when the scan was integrated (the poses and maps changed)."""
        if self.geometry is None:
            raise RuntimeError('configure_laser() first')
        if self.grids is None:
            raise RuntimeError("the particles' maps were released (release_maps): reset() first")
        odom = np.asarray(odom_pose, dtype=float).reshape(3)
        if not np.all(np.isfinite(odom)):
            raise ValueError('odometry pose must be finite, got %s' % (odom,))
        pr = self.params
        if np.shape(ranges) != self.geometry.angles.shape:
            raise ValueError('scan has %d beams, the laser %d'
                             % (np.size(ranges), self.geometry.n_beams))
        stamp = float(stamp)
        if self.count == 0:
            scan = self._prepare(ranges)
            self.poses[:] = odom
            self.last_odom = self.update_odom = odom
            self.drawn = self.poses.copy()
            self.last_update_time = stamp
            self._register(scan, np.zeros(1, np.int64))
            self.grids.copy_particles(np.zeros(self.n, np.int64))
            self.count = 1
            self._record(stamp, np.zeros(self.n, np.int64), np.ones(self.n, bool))
            return True
        move = relative(self.last_odom, odom)
        self.linear_distance += math.hypot(move[0], move[1])
        self.angular_distance += abs(move[2])
        # gmapping draws the motion noise at every scan, integrated or not
        self.drawn = self.motion.apply(self.drawn, move, self.rng)
        self.last_odom = odom
        due = (self.linear_distance >= pr.linearUpdate
               or self.angular_distance >= pr.angularUpdate
               or (pr.temporalUpdate >= 0 and stamp - self.last_update_time > pr.temporalUpdate))
        if not due:
            return False
        t0 = time.process_time()
        scan = self._prepare(ranges)
        predicted = compose(self.poses, relative(self.update_odom, odom))
        self.poses = self.drawn
        p = np.arange(self.n)
        parents = p
        pts = scan.match_points
        t1 = time.process_time()
        matched, scores = self.matcher.optimize(p, self.poses, pts, prior=predicted,
                                                dirs=scan.match_dirs)
        t2 = time.process_time()
        take = scores > pr.minimumScore
        self.poses[take] = matched[take]
        self.matched_last = int(take.sum())
        self.last_scores, ll = self.matcher.score_and_likelihood(p, self.poses, pts,
                                                                 scan.match_dirs)
        self.log_weights += ll
        self.weight_sum += ll
        w = normalize_log_weights(self.log_weights, 1.0 / (pr.ogain * self.n))
        self.neff = neff(w)
        t3 = time.process_time()
        if self.neff < pr.resampleThreshold * self.n:
            idx = systematic_resample(w, self.rng)
            self.poses = self.poses[idx]
            self.weight_sum = self.weight_sum[idx]
            self.log_weights = np.zeros(self.n)
            self.grids.copy_particles(idx)
            parents = idx
            take = take[idx]
            self.resamples += 1
            # copies of one parent are identical: integrate once, then share the result
            _, first, inv = np.unique(idx, return_index=True, return_inverse=True)
            self._register(scan, first)
            self.grids.copy_particles(first[inv])
        else:
            self._register(scan, p)
        t4 = time.process_time()
        self.timing = {'prepare': t1 - t0, 'match': t2 - t1, 'weights': t3 - t2,
                       'integrate': t4 - t3, 'total': t4 - t0}
        self.drawn = self.poses.copy()
        self.update_odom = odom
        self.last_update_time = stamp
        self.linear_distance = self.angular_distance = 0.0
        self.count += 1
        self._record(stamp, parents, take)
        return True

    def _record(self, stamp: float, parents: np.ndarray, matched: np.ndarray) -> None:
        # kept with particle_free_space too: the offline loop closure redraws the map
        # from them (a few MB for thousands of scans)
        self.history_ranges.append(self._ranges)
        self.history_stamps.append(stamp)
        self.history_poses.append(self.poses.copy())
        self.history_parents.append(np.asarray(parents, np.int32))
        self.history_matched.append(np.asarray(matched, bool).copy())

    def _lineage(self, particle: Optional[int] = None) -> np.ndarray:
        """(count,) index of a particle's (default: the best one's) ancestor at every
        integrated scan, following the resampling parents back."""
        k = self.best_index() if particle is None else int(particle)
        out = np.zeros(len(self.history_poses), np.int64)
        for t in range(len(self.history_poses) - 1, -1, -1):
            out[t] = k
            k = int(self.history_parents[t][k])
        return out

    def trajectory(self, particle: Optional[int] = None) -> np.ndarray:
        """(count, 4) rows stamp (s), x, y, theta (m, rad) of a particle's (default: the
        best one's) pose at every integrated scan, from its ancestors' history."""
        lineage = self._lineage(particle)
        out = np.zeros((len(lineage), 4))
        for t, k in enumerate(lineage):
            out[t, 0] = self.history_stamps[t]
            out[t, 1:] = self.history_poses[t][k]
        return out

    def matched_steps(self, particle: Optional[int] = None) -> np.ndarray:
        """(count,) bools along a particle's (default: the best one's) trajectory: True
        where its pose is its scan match's, False where the match scored at most
        minimumScore and the pose is the motion model's draw from the odometry: there
        the trajectory's step is the odometry's with sampling noise added, no
        measurement (the first scan counts as matched; so does every scan of a
        history without match flags, as ``map_from_trajectory``'s)."""
        lineage = self._lineage(particle)
        out = np.ones(len(lineage), bool)
        for t, k in enumerate(lineage[:len(self.history_matched)]):
            out[t] = bool(self.history_matched[t][k])
        return out

    def _prepare(self, ranges):
        pr = self.params
        self._ranges = np.asarray(ranges, dtype=np.float32).copy()
        return prepare_scan(ranges, self.geometry, self.range_min, self.range_max,
                            self.max_range, self.max_urange, pr.delta, pr.lskip,
                            pr.clear_no_return)

    def _register(self, scan, which):
        """Integrates ``scan`` into the maps of particles ``which`` at their poses."""
        if not self.params.particle_free_space:
            self.dropped_points += self.grids.integrate_hits(
                which, self.poses[which], scan.hit_points, self.params.kernelSize,
                FULLNESS_THRESHOLD)
            return
        self.dropped_points += self.grids.integrate(
            which, self.poses[which], scan.free_points, scan.hit_points,
            self.params.kernelSize, FULLNESS_THRESHOLD, outline=scan.outline)

    def trajectory_grid(self, particle: Optional[int] = None) -> TiledGrids:
        """A one-particle grid with every scan of a particle's (default: the best one's)
        trajectory ray-cast at its pose (free space and hits): slam_gmapping's
        updateMap. Kept between calls and only extended while the trajectory asked
        for starts with the poses it already holds (the best particle's lineage
        usually just grows); rebuilt when it does not."""
        traj = self.trajectory(particle)[:, 1:]
        pr = self.params
        grid, held = self._map_cache if self._map_cache is not None else (None, None)
        n0 = 0
        if grid is not None and len(held) <= len(traj) and np.array_equal(held, traj[:len(held)]):
            n0 = len(held)
        else:
            grid = TiledGrids(1, pr.delta, pr.xmin, pr.ymin, pr.xmax, pr.ymax)
        one = np.zeros(1, np.int64)
        for t in range(n0, len(traj)):
            scan = prepare_scan(self.history_ranges[t], self.geometry, self.range_min,
                                self.range_max, self.max_range, self.max_urange, pr.delta,
                                pr.lskip, pr.clear_no_return)
            grid.integrate(one, traj[t][None, :], scan.free_points, scan.hit_points,
                           pr.kernelSize, FULLNESS_THRESHOLD, outline=scan.outline)
        self._map_cache = (grid, traj.copy())
        return grid

    def release_maps(self) -> None:
        """Frees the particles' grids and the cached map at the end of a run, so that an
        offline step after the last scan (the replay's loop closure) reuses their memory
        instead of adding to it. The poses, weights, trajectories and scans stay, and so
        does the map drawn from a trajectory; process_scan and the particles' own maps
        (``particle_free_space``) refuse until reset()."""
        self.grids = self.matcher = self._map_cache = None

    def _map_source(self, particle):
        """(grid, index) whose known area is the published map of ``particle``."""
        if self.params.particle_free_space or not self.history_ranges:
            if self.grids is None:
                raise RuntimeError("the particles' maps were released (release_maps)")
            return self.grids, self.best_index() if particle is None else int(particle)
        return self.trajectory_grid(particle), 0

    # ------------------------------------------------------------ results
    def weights(self) -> np.ndarray:
        """Normalised particle weights (gmapping's gain applied)."""
        return normalize_log_weights(self.log_weights, 1.0 / (self.params.ogain * self.n))

    def best_index(self) -> int:
        """Index of the particle with the largest accumulated log-likelihood."""
        return int(np.argmax(self.weight_sum))

    def best_pose(self) -> np.ndarray:
        """Map-frame pose (x, y, theta) of the best particle at the last integrated scan."""
        return self.poses[self.best_index()].copy()

    def map_to_odom(self) -> np.ndarray:
        """The correction map -> odom (x, y, theta) from the best particle's pose."""
        if self.update_odom is None:
            return np.zeros(3)
        return compose(self.best_pose(), inverse(self.update_odom))

    def entropy(self) -> float:
        """Entropy of the particle weights (slam_gmapping's ~entropy)."""
        return weight_entropy(self.weights())

    def occupancy(self, particle: Optional[int] = None) -> Tuple[np.ndarray, Tuple[float, float]]:
        """hits / visits of a particle's grid over its known area (NaN where never
        visited) and the map-frame (x, y) of its lower-left corner."""
        grid, k = self._map_source(particle)
        hits, visits, origin = grid.known_dense(k)
        with np.errstate(invalid='ignore', divide='ignore'):
            occ = np.where(visits > 0, hits / np.maximum(visits, 1), np.nan)
        return occ, origin

    def occupancy_grid(self, particle: Optional[int] = None) -> 'OccupancyMap':
        """The best particle's map (or ``particle``'s) over its known area, as an
        :class:`OccupancyMap` (-1 unknown, 0 free, 100 hits / visits > occ_thresh)."""
        grid, k = self._map_source(particle)
        return _occupancy_map(grid, k, self.params)


def _occupancy_map(grid: TiledGrids, k: int, params: GMappingParams) -> OccupancyMap:
    """Grid ``k``'s known area as an OccupancyMap (occupied: hits / visits > occ_thresh)."""
    hits, visits, origin = grid.known_dense(k)
    data = np.full(hits.shape, -1, np.int8)
    known = visits > 0
    data[known] = np.where(hits[known] > params.occ_thresh * visits[known], 100, 0)
    return OccupancyMap(data, params.delta, origin)


def map_from_trajectory(params: GMappingParams, geometry: LaserGeometry, range_min: float,
                        range_max: float, poses: ArrayLike, ranges: list) -> OccupancyMap:
    """The map slam_gmapping's updateMap draws from a trajectory: every scan ``ranges[t]``
    ray-cast at ``poses[t]`` (x, y, theta of the base, m and rad) into a fresh grid.

    For maps of trajectories another SLAM made (C++ gmapping's, in the benchmark), so
    that both are drawn and scored the same way."""
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    if len(poses) != len(ranges) or len(poses) == 0:
        raise ValueError('need one scan per pose, got %d poses and %d scans'
                         % (len(poses), len(ranges)))
    one = GridSlamProcessor(dataclasses.replace(params, particles=1))
    one.configure_laser(geometry, range_min, range_max)
    one.history_poses = [p[None, :] for p in poses]
    one.history_parents = [np.zeros(1, np.int32) for _ in poses]
    one.history_stamps = [0.0] * len(poses)
    one.history_ranges = [np.asarray(r, dtype=np.float32) for r in ranges]
    return _occupancy_map(one.trajectory_grid(0), 0, params)
