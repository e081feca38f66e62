"""Artificial potential field of the report's planner node, and its local-minimum escape.

Pure numpy, no ROS: the planner node feeds it odometry poses and laser scans.

* :func:`attractive_force`: ``k_a e / |e|`` when ``|e| > 1 m``, ``k_a e`` when
  ``|e| <= 1 m`` (``e`` = goal - robot), k_a = 20.
* :func:`detect_obstacles`: the report's obstacle detection on the scan. A run of
  consecutive rays closer than the range of influence eta_0 is one obstacle, whose
  point of minimum distance is kept; the run that crosses the scan's wrap-around
  (last ray next to the first) is joined into one; a run longer than ``max_run``
  (20) rays is split in two, so the two walls of a corner are two obstacles. NaN and
  inf ranges are "no return" and belong to no run.
* :func:`repulsive_force`: the report's
  ``F_r = sum_i k_r / eta_i^2 (1/eta_i - 1/eta_0)^(gamma-1) grad eta_i`` over the
  obstacles with ``eta_i <= eta_0`` (k_r = 4, eta_0 = 1.2 m, gamma = 2). It is
  ``-grad U_r`` of ``U_r = k_r / gamma (1/eta - 1/eta_0)^gamma``.
  The report writes the obstacle point as ``(x + rho cos phi, y + rho sin phi)``
  (phi = yaw + beam angle) and ``eta_i`` as its distance ``rho``, the minimum over the
  obstacle's rays: the ``phi`` term of the gradient vanishes at that minimum and
  ``d eta / d rho`` is the unit vector ``(cos phi, sin phi)`` from the robot to the
  obstacle. Taken with respect to the robot's position, which is what moves, the
  gradient is its opposite, ``-(cos phi, sin phi)``: the force pushes the robot away
  from the obstacle.
* :class:`StuckDetector` (the local-minimum criterion: no progress towards the goal
  over a time window), :func:`clearances` (free distance along the four main
  directions heading, left, back, right, from the scan), :func:`choose_escape_goal`
  (a random goal along a free main direction); the state machine that ties them
  together with the global planner is :class:`progetto_esame.planning.navigator.Navigator`.

Angles in radians, distances in metres, forces in m/s^2 (unit mass: the control node
takes the force as the desired acceleration).
"""
import math
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..common.geometry import wrap_angle

__all__ = ['FieldParams', 'Scan', 'Obstacle', 'Command', 'attractive_force',
           'detect_obstacles', 'obstacle_points', 'repulsive_force', 'total_force',
           'StuckDetector', 'clearances', 'choose_escape_goal', 'MAIN_DIRECTIONS']

#: the four main directions of the report, as angles from the robot's heading (rad)
MAIN_DIRECTIONS = {'heading': 0.0, 'left': math.pi / 2, 'back': math.pi, 'right': -math.pi / 2}



@dataclass
class FieldParams:
    """Gains of the potential field (the report's values as defaults)."""
    k_a: float = 20.0                # attractive gain (m/s^2, and 1/s^2 in the linear form)
    attractive_switch: float = 1.0   # |e| (m) at and below which the linear form k_a e is used
    k_r: float = 4.0                 # repulsive gain
    eta_0: float = 1.2               # obstacle range of influence (m)
    gamma: float = 2.0
    max_run: int = 20                # runs longer than this many rays are split in two
    corner_prominence: float = 0.05  # m: a range peak this high inside a long run is a corner


@dataclass
class Scan:
    """A laser sweep: ranges (m, inf/NaN = no return) at angle_min + i angle_increment.

    ``laser_x``, ``laser_y`` are the laser's position in the robot's frame (its mount
    in the URDF: 0.1 m ahead of base_link)."""
    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_max: float = 4.0
    laser_x: float = 0.0
    laser_y: float = 0.0

    def __post_init__(self):
        self.ranges = np.asarray(self.ranges, dtype=float)

    @property
    def angles(self) -> np.ndarray:
        """Beam angles in the laser frame (rad)."""
        return self.angle_min + self.angle_increment * np.arange(len(self.ranges))

    @property
    def full_circle(self) -> bool:
        """True when the first and last rays are neighbours (the sweep closes on itself)."""
        n = len(self.ranges)
        return n > 2 and abs(self.angle_increment) * n >= 2.0 * math.pi - 1.5 * abs(self.angle_increment)

    def laser_pose(self, pose: Sequence[float]) -> Tuple[float, float, float]:
        """World pose of the laser given the robot's world pose (x, y, yaw)."""
        x, y, yaw = pose
        c, s = math.cos(yaw), math.sin(yaw)
        return (x + c * self.laser_x - s * self.laser_y, y + s * self.laser_x + c * self.laser_y, yaw)


@dataclass
class Obstacle:
    """One detected obstacle: its point of minimum distance and the run of rays it came from.

    ``first`` and ``last`` are ray indices (inclusive); ``last < first`` when the run
    crosses the wrap-around."""
    index: int
    rho: float       # range of the nearest ray (m)
    bearing: float   # its angle in the laser frame (rad)
    first: int
    last: int
    rays: int


@dataclass
class Command:
    """What the planner sends on /my_robot/cmd_planner (see planner_msg)."""
    acc_x: float = 0.0
    acc_y: float = 0.0
    theta_acc: float = 0.0
    stay_still: bool = False


def attractive_force(position: Sequence[float], goal: Sequence[float], k_a: float = 20.0,
                     switch: float = 1.0) -> np.ndarray:
    """The report's attractive force: ``k_a e/|e|`` for ``|e| > switch``, else ``k_a e``."""
    e = np.asarray(goal[:2], dtype=float) - np.asarray(position[:2], dtype=float)
    n = float(np.hypot(e[0], e[1]))
    if n > switch:
        return k_a * e / n
    return k_a * e


def _runs(mask: np.ndarray, wrap: bool) -> List[np.ndarray]:
    """Index arrays of the runs of True in ``mask``; with ``wrap`` the last and first join."""
    n = len(mask)
    if n == 0 or not mask.any():
        return []
    if mask.all():
        return [np.arange(n)]
    m = mask.astype(np.int8)
    d = np.diff(np.concatenate(([0], m, [0])))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1)          # exclusive
    runs = [np.arange(s, e) for s, e in zip(starts, ends)]
    if wrap and len(runs) > 1 and mask[0] and mask[-1]:
        runs[0] = np.concatenate((runs[-1], runs[0]))
        runs.pop()
    return runs


def _split_point(r: np.ndarray, prominence: float) -> int:
    """Where to cut a long run in two: after its most prominent interior range peak.

    The two walls of a corner meet where the range is a local maximum between the two
    walls' nearest points; when no peak stands ``prominence`` above both sides (a
    straight wall, a convex corner) the run is cut in the middle. Returns the size
    of the first part."""
    n = len(r)
    if n >= 3:
        left_min = np.minimum.accumulate(r)[:-2]             # min of r[:p] for p = 1..n-2
        right_min = np.minimum.accumulate(r[::-1])[::-1][2:]  # min of r[p+1:]
        prom = r[1:-1] - np.maximum(left_min, right_min)
        p = int(np.argmax(prom))
        if prom[p] > prominence:
            return p + 2                                      # the peak ends the first part
    return n // 2


def detect_obstacles(scan: Scan, eta_0: float = 1.2, max_run: int = 20,
                     corner_prominence: float = 0.05) -> List[Obstacle]:
    """The report's obstacle detection: one obstacle per run of rays closer than ``eta_0``.

    NaN/inf (no return) and non-positive ranges are never part of a run. The run that
    crosses the wrap-around of a full sweep is one obstacle; runs longer than
    ``max_run`` rays are split in two (see :func:`_split_point`), each part giving its
    own nearest point."""
    r = scan.ranges
    with np.errstate(invalid='ignore'):
        mask = np.isfinite(r) & (r > 0.0) & (r < eta_0)
    obstacles = []
    for run in _runs(mask, scan.full_circle):
        parts = [run]
        if len(run) > max_run:
            k = _split_point(r[run], corner_prominence)
            parts = [run[:k], run[k:]]
        for part in parts:
            i = int(part[np.argmin(r[part])])
            obstacles.append(Obstacle(index=i, rho=float(r[i]),
                                      bearing=float(scan.angle_min + scan.angle_increment * i),
                                      first=int(part[0]), last=int(part[-1]), rays=len(part)))
    return obstacles


def obstacle_points(obstacles: Sequence[Obstacle], scan: Scan,
                    pose: Sequence[float]) -> np.ndarray:
    """World positions (N, 2) of the obstacles' nearest points, seen from robot ``pose``."""
    lx, ly, yaw = scan.laser_pose(pose)
    if not obstacles:
        return np.zeros((0, 2))
    rho = np.array([o.rho for o in obstacles])
    phi = yaw + np.array([o.bearing for o in obstacles])
    return np.stack([lx + rho * np.cos(phi), ly + rho * np.sin(phi)], 1)


def repulsive_force(obstacles: Sequence[Obstacle], yaw: float, k_r: float = 4.0,
                    eta_0: float = 1.2, gamma: float = 2.0) -> np.ndarray:
    """The report's repulsive force, summed over the obstacles within ``eta_0``.

    eta_i is the obstacle's nearest range rho and phi_i = yaw + its bearing; each term
    is ``k_r / eta^2 (1/eta - 1/eta_0)^(gamma-1)`` along ``-(cos phi, sin phi)``, away
    from the obstacle (world frame, since phi includes the robot's yaw)."""
    if not obstacles:
        return np.zeros(2)
    eta = np.array([o.rho for o in obstacles])
    phi = yaw + np.array([o.bearing for o in obstacles])
    near = eta <= eta_0
    eta, phi = eta[near], phi[near]
    mag = k_r / eta ** 2 * (1.0 / eta - 1.0 / eta_0) ** (gamma - 1.0)
    return -np.array([np.sum(mag * np.cos(phi)), np.sum(mag * np.sin(phi))])


def total_force(pose: Sequence[float], goal: Sequence[float], scan: Scan,
                p: FieldParams = FieldParams()) -> Tuple[np.ndarray, np.ndarray, List[Obstacle]]:
    """Attractive plus repulsive force at ``pose``: (total, repulsive part, obstacles)."""
    obs = detect_obstacles(scan, p.eta_0, p.max_run, p.corner_prominence)
    f_r = repulsive_force(obs, pose[2], p.k_r, p.eta_0, p.gamma)
    f_a = attractive_force(pose, goal, p.k_a, p.attractive_switch)
    return f_a + f_r, f_r, obs


class StuckDetector:
    """Local-minimum criterion: the distance to the goal did not shrink by ``min_progress``
    (m) over the last ``window`` seconds.

    At the report's 0.066 m/s the robot covers 1.3 m in 20 s, so a robot that in that
    time got less than 0.2 m closer is held by the field (a local minimum, an
    oscillation between obstacles) rather than going around something."""

    def __init__(self, window: float = 20.0, min_progress: float = 0.2):
        self.window = float(window)
        self.min_progress = float(min_progress)
        self.best = math.inf
        self.t_best = None

    def reset(self, t: float, distance: float) -> None:
        """Starts a new window at time ``t`` (s) with the current distance (m)."""
        self.best = float(distance)
        self.t_best = float(t)

    def update(self, t: float, distance: float) -> bool:
        """Feeds a distance to the goal at time ``t``; True when stuck."""
        if self.t_best is None or t < self.t_best:        # first call, or time jumped back
            self.reset(t, distance)
            return False
        if distance < self.best - self.min_progress:
            self.reset(t, distance)
            return False
        return t - self.t_best >= self.window


def clearances(scan: Scan, half_width: float = 0.25,
               directions: Dict[str, float] = MAIN_DIRECTIONS) -> Dict[str, float]:
    """Free distance (m) from the robot's centre along each main direction.

    The scan's points are taken in the robot frame; along each direction the
    clearance is the nearest point inside the corridor of half-width ``half_width``
    (the robot's radius plus a margin), or the laser's ``range_max`` if none."""
    r = scan.ranges
    ok = np.isfinite(r) & (r > 0.0)
    a = scan.angles[ok]
    px = scan.laser_x + r[ok] * np.cos(a)
    py = scan.laser_y + r[ok] * np.sin(a)
    out = {}
    for name, d in directions.items():
        c, s = math.cos(d), math.sin(d)
        u = px * c + py * s           # along the direction
        v = -px * s + py * c          # across it
        inside = (np.abs(v) < half_width) & (u > 0.0)
        out[name] = float(u[inside].min()) if inside.any() else float(scan.range_max)
    return out


def choose_escape_goal(pose: Sequence[float], free: Dict[str, float], rng: np.random.Generator,
                       goal: Optional[Sequence[float]] = None, min_clearance: float = 1.5,
                       min_distance: float = 1.0, max_distance: float = 2.5,
                       margin: float = 0.5, bounds: Optional[Sequence[float]] = None,
                       exclude: Sequence[str] = (),
                       far_fraction: float = 1.0) -> Optional[Tuple[float, float, str]]:
    """A random goal along a free main direction, as the report escapes local minima.

    ``free`` are the clearances of :func:`clearances`; a direction is free when its
    clearance is at least ``min_clearance``. The direction is drawn at random among
    the free ones, leaving out those in ``exclude`` and, when ``goal`` is given, those
    pointing more than 100 deg away from it (each only while something else is free):
    going back the way the robot came, or straight away from the goal, only leads
    back into the same minimum. The distance is uniform in [far_fraction hi, hi],
    hi = min(max_distance, clearance - margin) (at least min_distance): with the
    default far_fraction 1 the goal is as far along the free direction as the
    clearance allows, which is what clears the end of the wall that held the robot
    (a short random hop is pulled straight back in). Goals outside ``bounds``
    (xmin, ymin, xmax, ymax) are pulled back inside. Returns (x, y, direction), or
    None when no direction is free."""
    x, y, yaw = pose
    names = [n for n in MAIN_DIRECTIONS if free.get(n, 0.0) >= min_clearance]
    keep = [n for n in names if n not in exclude]
    names = keep or names
    if goal is not None:
        to_goal = math.atan2(goal[1] - y, goal[0] - x)
        keep = [n for n in names
                if abs(wrap_angle(yaw + MAIN_DIRECTIONS[n] - to_goal)) <= math.radians(100.0)]
        names = keep or names
    if not names:
        return None
    name = names[int(rng.integers(len(names)))]
    hi = min(max_distance, free[name] - margin)
    lo = max(min_distance, far_fraction * hi)
    dist = float(rng.uniform(lo, hi)) if hi > lo else max(min_distance, hi)
    a = yaw + MAIN_DIRECTIONS[name]
    gx, gy = x + dist * math.cos(a), y + dist * math.sin(a)
    if bounds is not None:
        xmin, ymin, xmax, ymax = bounds
        gx, gy = min(max(gx, xmin), xmax), min(max(gy, ymin), ymax)
    return gx, gy, name
