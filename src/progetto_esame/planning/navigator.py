"""The navigator: drives to one goal along the global planner's path with the potential field.

The state machine that used to live in potential_field.py, now fed with the SLAM map
(no ROS, no world file):

* with a map (:meth:`Navigator.set_map`), the :class:`GlobalPlanner` keeps a shortest
  path on the inflated grid from the robot to the goal; the report's potential field
  pulls towards the point ``lookahead`` m along it (the attractive goal) and its
  repulsion stays the local obstacle avoidance. Without a map (the first scans) the
  field pulls at the goal itself, as the report's planner did.
* narrow passages: the field's eta_0 shrinks to the narrowest clearance along the next
  ``eta_0 + lookahead`` m of path (times ``eta_clearance_factor``, at least ``eta_min``),
  so a doorway the path goes through does not push the robot back out: with the
  report's eta_0 = 1.2 m both jambs of a 0.8 m doorway would be inside the range of
  influence and together repel more than k_a attracts (see docs/planning.md).
* local minima (no progress along the path in ``stuck_window`` s): first the path's
  next stretch is marked blocked and the path replanned (``max_replans`` times for
  one goal), then the report's random escape goals along a free main direction.

Angles in radians, distances in metres, forces in m/s^2.
"""
import math
from dataclasses import dataclass
from dataclasses import field as dc_field
from typing import List, Optional, Sequence, Tuple

import numpy as np

from ..common.geometry import wrap_angle
from .global_planner import GlobalPlanner, PlannerParams, lookahead_point, path_clearance, path_length
from .potential_field import (
    MAIN_DIRECTIONS,
    Command,
    FieldParams,
    Obstacle,
    Scan,
    StuckDetector,
    choose_escape_goal,
    clearances,
    total_force,
)

__all__ = ['NavParams', 'Navigator']


@dataclass
class NavParams:
    """How the :class:`Navigator` drives to a goal and escapes local minima."""
    field: FieldParams = dc_field(default_factory=FieldParams)
    goal_tolerance: float = 0.15         # m: goal reached
    near_goal_radius: float = 0.6        # m: a stuck robot this close to its goal has arrived
    near_goal_window: float = 5.0        # s: ... when it got no 5 cm closer in this time
    stuck_window: float = 20.0           # s of sim time without progress = local minimum
    stuck_progress: float = 0.2          # m of progress needed in that window
    escape_time: float = 60.0            # s: the longest drive to one random goal
    escape_goals: int = 2                # random goals in one escape, one after the other
    escape_min_clearance: float = 1.5    # m: a main direction is free beyond this
    escape_min_distance: float = 1.0     # m: random goal distance range
    escape_max_distance: float = 2.5
    escape_margin: float = 0.5           # m kept from the obstacle along the chosen direction
    escape_far_fraction: float = 1.0     # distance drawn in [f, 1] x the room along the direction
    escape_tolerance: float = 0.25       # m: an escape goal counts as reached
    escape_stuck_window: float = 20.0    # s: an escape goal without progress is abandoned (a
                                         # half turn on the spot alone takes 11 s)
    max_escapes: int = 6                 # escapes for one goal before it is declared unreachable
    corridor_half_width: float = 0.25    # m: robot radius 0.165 + margin, for clearances
    use_global_planner: bool = True      # False: the report's planner (pull at the goal itself)
    planner: PlannerParams = dc_field(default_factory=PlannerParams)
    eta_min: float = 0.3                 # m: the smallest eta_0 a narrow passage shrinks it to
    eta_clearance_factor: float = 1.0    # eta_0 = this x the path's narrowest clearance ahead
    max_replans: int = 2                 # stuck: replans around blocked cells before escaping
    align_angle: float = 1.75            # rad: a new target further off the heading than this
                                         # is first faced by turning on the spot
    align_done: float = 0.3              # rad: ... until it is this close to the heading
    spin_acc: float = 1.0                # rad/s^2: theta_acc of the turns on the spot


class Navigator:
    """Drives to one goal along the global path with the potential field; replans and
    escapes local minima.

    :meth:`step` returns a :class:`Command` and the navigator's ``status``:
    ``'moving'``, ``'escaping'``, ``'reached'``, ``'failed'`` (stuck with escapes
    disabled or exhausted), or ``'idle'`` (no goal). :meth:`set_map` feeds the SLAM
    map (values as nav_msgs/OccupancyGrid).

    A target (goal, path or escape goal) behind the robot is first faced by turning
    on the spot (``theta_acc``): asking the control to accelerate straight backwards
    leaves it no good side to turn to."""

    def __init__(self, params: NavParams = None, rng: np.random.Generator = None,
                 bounds: Optional[Sequence[float]] = None):
        self.p = params or NavParams()
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.bounds = bounds
        self.goal = None
        self.status = 'idle'
        self.allow_escape = True
        self.escapes = 0
        self.replans = 0
        self.escape_goal = None          # (x, y, direction) while escaping
        self.planner = (GlobalPlanner(self.p.planner, extent=bounds) if self.p.use_global_planner
                        else None)
        self.path: Optional[np.ndarray] = None
        self.lookahead: Optional[Tuple[float, float]] = None
        self.eta_0 = self.p.field.eta_0  # the range of influence in use (shrinks in doorways)
        self._plan = True
        self._substitute = None
        self._replanned = False
        self._escape_until = 0.0
        self._escape_left = 0
        self._stuck = StuckDetector(self.p.stuck_window, self.p.stuck_progress)
        self._escape_stuck = StuckDetector(self.p.escape_stuck_window, 0.1)
        self._near_goal = StuckDetector(self.p.near_goal_window, 0.05)
        self._align_sign = 0.0           # != 0 while turning on the spot towards the target
        self.force = np.zeros(2)
        self.repulsive = np.zeros(2)
        self.obstacles: List[Obstacle] = []
        self.log: List[str] = []         # what happened, for the node to log

    @property
    def has_map(self) -> bool:
        """True once a map was given (the global planner is in use)."""
        return self.planner is not None and self.planner.has_map

    def set_map(self, data: np.ndarray, resolution: float, origin: Sequence[float],
                t: float = 0.0) -> None:
        """A new SLAM map (rows = y, int8 -1 / 0..100, m per cell, origin x, y of cell 0, 0)."""
        if self.planner is None:
            return
        if self.planner.set_map(data, resolution, origin, t, self.path):
            # the map changed the way (a wall seen across the old path): a longer path
            # is not a lack of progress, so the stuck window starts again from it
            self._replanned = True

    def set_goal(self, goal: Optional[Sequence[float]], t: float = 0.0,
                 allow_escape: bool = True, plan: bool = True) -> None:
        """A new goal (map x, y), or None to stop; resets the escape bookkeeping.
        ``plan`` False drives straight at it (the exploration's 1 m steps)."""
        self.goal = None if goal is None else (float(goal[0]), float(goal[1]))
        self.status = 'idle' if goal is None else 'moving'
        self.allow_escape = allow_escape
        self.escapes = 0
        self.replans = 0
        self.escape_goal = None
        self.path = None
        self.lookahead = None
        self._plan = bool(plan)
        self._substitute = None
        if self.planner is not None:
            self.planner.set_goal(self.goal if plan else None)
        self._stuck.t_best = None
        self._near_goal.t_best = None
        self._align_sign = None          # decided at the first step, from the pose

    @property
    def target(self) -> Optional[Tuple[float, float]]:
        """Where the field pulls now: the escape goal while escaping, else the point
        along the path, else the goal."""
        if self.escape_goal is not None:
            return self.escape_goal[:2]
        if self.lookahead is not None:
            return self.lookahead
        return self.goal

    def _update_path(self, pose) -> None:
        self.path = None
        self.lookahead = None
        if not (self._plan and self.has_map and self.goal is not None):
            return
        self.path = self.planner.path(pose[0], pose[1])
        if self.path is not None:
            la = lookahead_point(self.path, pose, self.p.planner.lookahead)
            self.lookahead = (float(la[0]), float(la[1]))

    def _progress_distance(self, pose) -> float:
        """What must shrink for progress: the path's length left, else the straight distance."""
        if self.path is not None:
            return path_length(self.path) + math.hypot(self.path[0][0] - pose[0],
                                                       self.path[0][1] - pose[1])
        return math.hypot(self.goal[0] - pose[0], self.goal[1] - pose[1])

    def _field_params(self, pose) -> FieldParams:
        """The field's gains, eta_0 shrunk to the clearance of the path ahead."""
        fp = self.p.field
        eta = fp.eta_0
        if self.path is not None and self.escape_goal is None:
            c = path_clearance(self.planner.costmap, self.path, pose,
                               fp.eta_0 + self.p.planner.lookahead)
            eta = min(fp.eta_0, max(self.p.eta_min, self.p.eta_clearance_factor * c))
        self.eta_0 = eta
        if eta == fp.eta_0:
            return fp
        return FieldParams(fp.k_a, fp.attractive_switch, fp.k_r, eta, fp.gamma, fp.max_run,
                           fp.corner_prominence)

    def _start_escape(self, t: float, pose, scan: Scan, first: bool) -> bool:
        free = clearances(scan, self.p.corridor_half_width)
        exclude = ()
        if self.escape_goal is not None:
            # do not go straight back where the last escape goal came from
            exclude = ('back',)
        # away from the goal is left out: the path's point when there is one, else the goal
        toward = self.lookahead if self.lookahead is not None else self.goal
        g = choose_escape_goal(pose, free, self.rng, toward, self.p.escape_min_clearance,
                               self.p.escape_min_distance, self.p.escape_max_distance,
                               self.p.escape_margin, self.bounds, exclude,
                               self.p.escape_far_fraction)
        if g is None:
            best = max(free, key=free.get)
            d = max(0.3, 0.5 * free[best])
            a = pose[2] + MAIN_DIRECTIONS[best]
            g = (pose[0] + d * math.cos(a), pose[1] + d * math.sin(a), best)
        self.escape_goal = g
        self._align_sign = None
        self._escape_until = t + self.p.escape_time
        if first:
            self.escapes += 1
            self._escape_left = self.p.escape_goals
        self._escape_left -= 1
        self._escape_stuck.reset(t, math.hypot(g[0] - pose[0], g[1] - pose[1]))
        self.status = 'escaping'
        self.log.append('local minimum near (%.2f, %.2f): escape %d, random goal (%.2f, %.2f) '
                        'to the %s (clearances %s)' % (
                            pose[0], pose[1], self.escapes, g[0], g[1], g[2],
                            ', '.join('%s %.1f' % kv for kv in free.items())))
        return True

    def _end_escape(self, t: float, pose) -> None:
        self.escape_goal = None
        self._align_sign = None
        self.status = 'moving'
        self._update_path(pose)
        self._stuck.reset(t, self._progress_distance(pose))

    def _replan_blocked(self, t: float, pose) -> None:
        """Marks the path's next stretch blocked and plans again (a local minimum's first cure)."""
        ahead = lookahead_point(self.path, pose, 0.5)
        self.replans += 1
        self.planner.block(float(ahead[0]), float(ahead[1]), t)
        self.log.append('local minimum near (%.2f, %.2f): path blocked at (%.2f, %.2f), '
                        'replan %d' % (pose[0], pose[1], ahead[0], ahead[1], self.replans))
        self._update_path(pose)
        self._align_sign = None
        self._stuck.reset(t, self._progress_distance(pose))

    def step(self, t: float, pose: Sequence[float], scan: Scan) -> Command:
        """One planning step at sim time ``t`` (s) from robot ``pose`` (x, y, yaw)."""
        if self.goal is None:
            self.force = np.zeros(2)
            return Command(stay_still=True)
        if self.status in ('reached', 'failed'):
            self.force = np.zeros(2)
            return Command(stay_still=True)
        x, y = pose[0], pose[1]
        self._update_path(pose)
        gx, gy = self.goal
        if self.path is not None and (self.path[-1][0], self.path[-1][1]) != self.goal:
            # the goal is on an obstacle of the map: its nearest free place stands for it
            gx, gy = float(self.path[-1][0]), float(self.path[-1][1])
            if self._substitute != (gx, gy):
                self._substitute = (gx, gy)
                self.log.append('goal (%.2f, %.2f) lies on an obstacle of the map: going to the '
                                'nearest free place (%.2f, %.2f)' % (self.goal[0], self.goal[1],
                                                                     gx, gy))
        d_goal = math.hypot(gx - x, gy - y)
        if d_goal <= self.p.goal_tolerance:
            self.status = 'reached'
            self.escape_goal = None
            self.force = np.zeros(2)
            return Command(stay_still=True)
        progress = self._progress_distance(pose)
        if self._replanned:
            self._replanned = False
            if self._stuck.t_best is not None and progress > self._stuck.best:
                self._stuck.reset(t, progress)
        if self.escape_goal is not None:
            eg = self.escape_goal
            d_esc = math.hypot(eg[0] - x, eg[1] - y)
            done = (d_esc <= self.p.escape_tolerance or t >= self._escape_until
                    or self._escape_stuck.update(t, d_esc))
            if done:
                if self._escape_left > 0:
                    self._start_escape(t, pose, scan, first=False)
                else:
                    self._end_escape(t, pose)
        elif self._align_sign:
            pass                         # turning on the spot: no progress expected
        elif self._stuck.update(t, progress) or (
                d_goal <= self.p.near_goal_radius and self._near_goal.update(t, d_goal)):
            if d_goal <= self.p.near_goal_radius:
                self.log.append('held %.2f m from goal (%.2f, %.2f) by obstacles: taken as '
                                'reached' % (d_goal, self.goal[0], self.goal[1]))
                self.status = 'reached'
                self.force = np.zeros(2)
                return Command(stay_still=True)
            if self.path is not None and self.replans < self.p.max_replans and self.allow_escape:
                self._replan_blocked(t, pose)
            elif not self.allow_escape or self.escapes >= self.p.max_escapes:
                self.status = 'failed'
                self.log.append('goal (%.2f, %.2f) not reached: stuck %.2f m from it after %d '
                                'replans, %d escapes' % (self.goal[0], self.goal[1], d_goal,
                                                         self.replans, self.escapes))
                self.force = np.zeros(2)
                return Command(stay_still=True)
            else:
                self._start_escape(t, pose, scan, first=True)
        cmd = self._align(t, pose)
        if cmd is not None:
            return cmd
        f, f_r, obs = total_force(pose, self.target, scan, self._field_params(pose))
        self.force, self.repulsive, self.obstacles = f, f_r, obs
        return Command(acc_x=float(f[0]), acc_y=float(f[1]))

    def _align(self, t: float, pose) -> Optional[Command]:
        """Turn-on-the-spot command while the new target is still behind, else None."""
        tx, ty = self.target
        err = wrap_angle(math.atan2(ty - pose[1], tx - pose[0]) - pose[2])
        if self._align_sign is None:     # a new target: face it first if it is behind
            self._align_sign = math.copysign(1.0, err) if abs(err) > self.p.align_angle else 0.0
        if self._align_sign and abs(err) > self.p.align_done:
            self.force = np.zeros(2)
            return Command(theta_acc=self._align_sign * self.p.spin_acc)
        if self._align_sign:
            self._align_sign = 0.0
            # the turn took time: progress is measured from now on
            self._stuck.reset(t, self._progress_distance(pose))
            if self.escape_goal is not None:
                eg = self.escape_goal
                self._escape_stuck.reset(t, math.hypot(eg[0] - pose[0], eg[1] - pose[1]))
        return None
