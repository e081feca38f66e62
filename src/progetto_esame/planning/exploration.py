"""The report's exploration routine, as a state machine fed with poses and scans (no ROS).

At an area's reference point the robot spins 360 deg looking for markers; then it
repeats the main cycle "1 m forward, spin 360 deg" until an obstacle ahead is closer
than 2.2 m. Then it picks left or right at random, takes the other side if the chosen
one is blocked, turns 180 deg if both are, and goes on with the main cycle. Looking
for the marker is the camera's and the mission's business: the mission simply stops
the routine when the wanted marker is seen.

The report leaves open when a room is done. Here (:class:`ExploreParams`): after
``max_cycles`` forward-and-spin cycles (6: with the initial spin that is seven full
looks around from points 1 m apart), or when the robot is boxed in (``max_turns``
turns in a row without a free direction), or after ``time_budget`` seconds of sim time
in the area, or when a step ends within ``revisit_radius`` of a point it has already
spun at (it has nowhere new to look from: between two walls it would otherwise turn
back and forth, repeating the same two looks until ``max_cycles``). Forward steps whose
end would leave the room's bounds (less ``room_margin``) count as blocked, so the
routine explores the room it was sent to.

When the routine ends without the room's marker, :class:`FrontierExplorer` goes on on
the SLAM map, as explore_lite does: it drives (with the navigator, on the global
path) to the nearest reachable frontier inside the room's bounds, spins 360 deg there
for the camera, and picks the next one, until no reachable frontier is left in the
room; then, with ``view_goals``, it drives to look at the room's surfaces the camera
has not looked at yet (progetto_esame.planning.coverage: the laser maps 4 m all round,
the camera reads a marker only in front and nearer), until none is left (or
``frontier_budget`` s are used). A frontier or viewpoint reached, or given up, is not
chosen again (``frontier_exclude_radius``).
"""
import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from ..common.geometry import wrap_angle
from .coverage import ViewCoverage, view_goal
from .global_planner import find_frontiers
from .navigator import Navigator
from .potential_field import MAIN_DIRECTIONS, Command, Scan, clearances

__all__ = ['ExploreParams', 'Explorer', 'FrontierExplorer', 'Spin']


@dataclass
class ExploreParams:
    """Numbers of the exploration routine (the report's as defaults)."""
    step: float = 1.0                 # m driven straight in each main cycle
    obstacle_distance: float = 2.2    # m: a direction with an obstacle closer than this is blocked
    spin_acc: float = 1.0             # rad/s^2: theta_acc of spins and turns
    spin_timeout: float = 60.0        # s: a 360 deg spin takes 23 s at 0.275 rad/s
    turn_tolerance: float = 0.03      # rad: a spin or turn stops this short of its angle
    step_timeout: float = 45.0        # s: 1 m takes 15 s at 0.066 m/s
    max_cycles: int = 6               # forward-and-spin cycles, then the area is done
    max_turns: int = 4                # turns in a row without a step: boxed in, done
    time_budget: float = 480.0        # s of sim time in one area
    room_margin: float = 0.4          # m kept inside the room's bounds by the steps
    # m: a step ending this close to a point the routine has already spun at ends the
    # routine (it has nowhere new to look from: a turn back between two walls would
    # only repeat the same two looks until max_cycles); 0 turns the rule off
    revisit_radius: float = 0.5
    corridor_half_width: float = 0.25  # m: robot radius 0.165 + margin
    frontier_min_size: int = 3        # planning cells (0.1 m): smaller frontiers are noise
    frontier_timeout: float = 120.0   # s: the longest drive to one frontier
    frontier_budget: float = 600.0    # s of sim time for a room's frontiers
    frontier_exclude_radius: float = 0.6  # m: a frontier near one visited is not chosen again
    frontier_spin: bool = True        # spin 360 deg at each frontier (the camera looks around)
    # after the laser's frontiers, the surfaces the camera has not looked at (coverage.py)
    view_goals: bool = True
    view_range: float = 2.5           # m: a surface nearer than this in the camera's view is seen
    camera_half_fov: float = 0.6      # rad: half the field of view counted as looked at


class Spin:
    """Turns on the spot by ``angle`` (rad, + = counter-clockwise), measured on the yaw.

    The yaw's wrapped increments are summed, so a full 2 pi turn is measured
    correctly; ``theta_acc`` of the command has the angle's sign."""

    def __init__(self, angle: float, acc: float, tolerance: float, timeout: float):
        self.angle = float(angle)
        self.acc = abs(float(acc))
        self.tolerance = float(tolerance)
        self.timeout = float(timeout)
        self.turned = 0.0
        self._last = None
        self._t0 = None
        self.done = False
        self.timed_out = False

    def step(self, t: float, yaw: float) -> Command:
        """The command for this step; sets ``done`` once the angle is covered."""
        if self._last is None:
            self._last, self._t0 = yaw, t
        self.turned += wrap_angle(yaw - self._last)
        self._last = yaw
        if abs(self.turned) >= abs(self.angle) - self.tolerance:
            self.done = True
        elif t - self._t0 > self.timeout:
            self.done = self.timed_out = True
        if self.done:
            return Command(stay_still=True)
        return Command(theta_acc=math.copysign(self.acc, self.angle))


class Explorer:
    """The exploration routine for one area (state in ``state``, ending with ``'done'``).

    ``bounds`` (xmin, ymin, xmax, ymax) is the room the routine must stay in, or None.
    ``navigator`` drives the 1 m steps with the potential field (escapes disabled: a
    step that cannot be completed just ends the step). ``events`` collects what
    happened, for the node to log."""

    def __init__(self, navigator: Navigator, params: ExploreParams = None,
                 rng: np.random.Generator = None, bounds: Optional[Sequence[float]] = None,
                 name: str = 'area'):
        self.nav = navigator
        self.p = params or ExploreParams()
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.bounds = bounds
        self.name = name
        self.state = 'start'
        self.reason = ''
        self.cycles = 0
        self.turns_in_a_row = 0
        self.t_start = None
        self.events = []
        self._spin = None
        self._t_step = 0.0
        self.spun_at = []                # (x, y) m of every full look around so far

    @property
    def done(self) -> bool:
        return self.state == 'done'

    def _inside(self, x: float, y: float) -> bool:
        if self.bounds is None:
            return True
        xmin, ymin, xmax, ymax = self.bounds
        m = self.p.room_margin
        return xmin + m <= x <= xmax - m and ymin + m <= y <= ymax - m

    def blocked(self, pose: Sequence[float], scan: Scan) -> dict:
        """For each main direction: True when an obstacle is closer than
        ``obstacle_distance`` along it, or a step that way would leave the room."""
        free = clearances(scan, self.p.corridor_half_width)
        out = {}
        for name, a in MAIN_DIRECTIONS.items():
            h = pose[2] + a
            end = (pose[0] + self.p.step * math.cos(h), pose[1] + self.p.step * math.sin(h))
            out[name] = free[name] < self.p.obstacle_distance or not self._inside(*end)
        return out

    def _finish(self, t: float, reason: str) -> Command:
        self.state = 'done'
        self.reason = reason
        self.events.append('%s explored (%s): %d cycles in %.0f s' % (
            self.name, reason, self.cycles, t - self.t_start))
        self.nav.set_goal(None)
        return Command(stay_still=True)

    def _start_spin(self, angle: float, state: str) -> None:
        self._spin = Spin(angle, self.p.spin_acc, self.p.turn_tolerance, self.p.spin_timeout)
        self.state = state

    def step(self, t: float, pose: Sequence[float], scan: Scan) -> Command:
        """One step of the routine at sim time ``t`` from ``pose`` (x, y, yaw)."""
        if self.state == 'done':
            return Command(stay_still=True)
        if self.t_start is None:
            self.t_start = t
            self.events.append('%s: exploring from (%.2f, %.2f)' % (self.name, pose[0], pose[1]))
            self.spun_at.append((pose[0], pose[1]))
            self._start_spin(2.0 * math.pi, 'spin')
        if t - self.t_start > self.p.time_budget:
            return self._finish(t, 'time budget of %.0f s used' % self.p.time_budget)
        if self.state in ('spin', 'spin_cycle', 'turn'):
            cmd = self._spin.step(t, pose[2])
            if not self._spin.done:
                return cmd
            if self._spin.timed_out:
                self.events.append('%s: turn of %.0f deg timed out after %.0f deg' % (
                    self.name, math.degrees(self._spin.angle), math.degrees(self._spin.turned)))
            if self.state == 'spin_cycle' and self.cycles >= self.p.max_cycles:
                return self._finish(t, '%d cycles done' % self.cycles)
            self.state = 'check'
            return Command(stay_still=True)
        if self.state == 'check':
            return self._check(t, pose, scan)
        if self.state == 'forward':
            cmd = self.nav.step(t, pose, scan)
            if self.nav.status in ('reached', 'failed') or t - self._t_step > self.p.step_timeout:
                self.cycles += 1
                self.nav.set_goal(None)
                if self._revisit(pose):
                    return self._finish(t, 'back at (%.2f, %.2f), looked around from there '
                                        'already' % (pose[0], pose[1]))
                self.spun_at.append((pose[0], pose[1]))
                self._start_spin(2.0 * math.pi, 'spin_cycle')
                return Command(stay_still=True)
            return cmd
        raise RuntimeError('unknown exploration state %r' % self.state)

    def _revisit(self, pose: Sequence[float]) -> bool:
        """True when ``pose`` is within ``revisit_radius`` m of a point already spun at."""
        r = self.p.revisit_radius
        return r > 0.0 and any(math.hypot(pose[0] - x, pose[1] - y) < r for x, y in self.spun_at)

    def _check(self, t: float, pose: Sequence[float], scan: Scan) -> Command:
        blocked = self.blocked(pose, scan)
        if not blocked['heading']:
            self.turns_in_a_row = 0
            goal = (pose[0] + self.p.step * math.cos(pose[2]),
                    pose[1] + self.p.step * math.sin(pose[2]))
            self.nav.set_goal(goal, t, allow_escape=False, plan=False)
            self._t_step = t
            self.state = 'forward'
            return Command(stay_still=True)
        if self.turns_in_a_row >= self.p.max_turns:
            return self._finish(t, 'boxed in')
        self.turns_in_a_row += 1
        side = ('left', 'right')[int(self.rng.integers(2))]
        other = 'right' if side == 'left' else 'left'
        if blocked[side]:
            side = other
        if blocked[side]:
            angle, side = math.pi, 'back'
        else:
            angle = MAIN_DIRECTIONS[side]
        self.events.append('%s: obstacle ahead at (%.2f, %.2f), turning %s' % (
            self.name, pose[0], pose[1], side))
        self._start_spin(angle, 'turn')
        return Command(stay_still=True)


class FrontierExplorer:
    """Frontier exploration of one room on the SLAM map (state ``state``, ends ``'done'``).

    Needs a navigator with a map (:meth:`Navigator.set_map`). ``cycles`` carries the
    report's routine's count on, for the mission's summary."""

    def __init__(self, navigator: Navigator, params: ExploreParams = None,
                 bounds: Optional[Sequence[float]] = None, name: str = 'area', cycles: int = 0,
                 coverage: Optional[ViewCoverage] = None):
        self.nav = navigator
        self.coverage = coverage
        self.p = params or ExploreParams()
        self.bounds = bounds
        self.name = name
        self.cycles = cycles
        self.state = 'pick'
        self.reason = ''
        self.visited = []                # frontier points reached or given up
        self.events = []
        self.t_start = None
        self._t_goal = 0.0
        self._spin = None

    @property
    def done(self) -> bool:
        return self.state == 'done'

    def _finish(self, t: float, reason: str) -> Command:
        self.state = 'done'
        self.reason = reason
        self.events.append('%s frontiers done (%s): %d visited in %.0f s' % (
            self.name, reason, len(self.visited), t - self.t_start))
        self.nav.set_goal(None)
        return Command(stay_still=True)

    def step(self, t: float, pose: Sequence[float], scan: Scan) -> Command:
        """One step at sim time ``t`` from ``pose`` (x, y, yaw)."""
        if self.state == 'done':
            return Command(stay_still=True)
        if self.t_start is None:
            self.t_start = t
        if t - self.t_start > self.p.frontier_budget:
            return self._finish(t, 'frontier budget of %.0f s used' % self.p.frontier_budget)
        if self.state == 'pick':
            cm = self.nav.planner.costmap if self.nav.planner is not None else None
            if cm is None:
                return self._finish(t, 'no map')
            fr = find_frontiers(cm, pose, self.bounds, self.p.frontier_min_size, self.visited,
                                self.p.frontier_exclude_radius)
            if fr:
                goal = fr[0].point
                self.events.append('%s: frontier at (%.2f, %.2f), %d cells, path cost %.1f m' % (
                    self.name, goal[0], goal[1], fr[0].size, fr[0].cost))
            else:
                vg = None
                if self.p.view_goals and self.coverage is not None and self.bounds is not None:
                    vg = view_goal(cm, self.coverage, pose, self.bounds, self.visited,
                                   self.p.frontier_exclude_radius)
                if vg is None:
                    return self._finish(t, 'no reachable frontier or unseen surface left')
                goal = vg.point
                self.events.append('%s: to look at (%.2f, %.2f) (%d surface cells the camera has '
                                   'not seen) from (%.2f, %.2f), path cost %.1f m' % (
                                       self.name, vg.target[0], vg.target[1], vg.cells,
                                       goal[0], goal[1], vg.cost))
            self.nav.set_goal(goal, t)
            self._t_goal = t
            self.state = 'drive'
            return Command(stay_still=True)
        if self.state == 'drive':
            cmd = self.nav.step(t, pose, scan)
            st = self.nav.status
            if st in ('reached', 'failed') or t - self._t_goal > self.p.frontier_timeout:
                self.visited.append(self.nav.goal)
                self.nav.set_goal(None)
                if st == 'reached' and self.p.frontier_spin:
                    self._spin = Spin(2.0 * math.pi, self.p.spin_acc, self.p.turn_tolerance,
                                      self.p.spin_timeout)
                    self.state = 'spin'
                else:
                    self.state = 'pick'
                return Command(stay_still=True)
            return cmd
        if self.state == 'spin':
            cmd = self._spin.step(t, pose[2])
            if self._spin.done:
                self.state = 'pick'
            return cmd
        raise RuntimeError('unknown frontier state %r' % self.state)
