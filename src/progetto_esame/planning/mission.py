"""The mission of the report, as a sequencer fed with poses, scans and markers (no ROS).

The robot visits the rooms in order (default room 3, room 2, room 1, as in the
report's run): it drives to each room's reference point with the potential field
(escaping local minima) and runs the exploration routine there. Every marker seen is
recorded with where the robot was; the wanted one ends the exploration at once,
another one found in a room (exploring it, or inside it on the way to its reference
point) ends that room (the report: "otherwise adds the marker to the list and proceeds
to the next room"). When the report's routine ends without the room's marker, the
room's frontiers are explored (:class:`FrontierExplorer`) until none is reachable.
When it is found, or every room is explored, the robot drives back to its start and
the mission is finished (the node then saves the map).

What the mission knows of the world: the rooms it is given (name, reference point,
bounds), the mission's bounds, the start; and, through :meth:`Mission.set_map`, the
SLAM map. No wall, obstacle or door of the world file enters a decision: the
navigator plans on the map (progetto_esame.planning.navigator).

A user may send the robot to another area at any time (:meth:`Mission.request_area`,
the node's ``rosparam set /x_f`` ``/y_f``): that area is driven to and explored next,
then the interrupted room is started again and the mission goes on. A new request
while still driving to the user's area moves that area (setting /x_f, then /y_f,
gives one area, not two). Goals that are not finite numbers, lie outside the
mission's bounds, or on an occupied or inflated cell of the map are refused with the
reason; on an unknown cell they are accepted and planned optimistically
(:func:`validate_goal`).
"""
import math
from dataclasses import dataclass, field
from typing import List, Optional, Sequence, Tuple

import numpy as np

from .coverage import ViewCoverage
from .exploration import ExploreParams, Explorer, FrontierExplorer
from .global_planner import CostMap
from .navigator import Navigator, NavParams
from .potential_field import Command, Scan

__all__ = ['Area', 'MissionParams', 'Mission', 'GotoMission', 'validate_goal']


@dataclass
class Area:
    """Somewhere to explore: a room of the world, an area the user asked for, or home."""
    name: str
    x: float
    y: float
    bounds: Optional[Tuple[float, float, float, float]] = None
    kind: str = 'room'          # 'room', 'user' or 'start'


@dataclass
class MissionParams:
    """What the mission does: rooms in order, the marker wanted, how hard to try."""
    rooms: List[str] = field(default_factory=lambda: ['room3', 'room2', 'room1'])
    wanted_marker: str = 'id1'
    home_attempts: int = 3            # drives home (each with its escapes) before giving up
    # the report: a marker that is not the wanted one is added to the list and the
    # robot proceeds to the next room (False: explore the room to its end anyway)
    next_room_on_marker: bool = True
    frontiers: bool = True            # after the report's routine, the room's frontiers


def validate_goal(costmap: Optional[CostMap], bounds: Optional[Sequence[float]], x, y
                  ) -> Tuple[bool, str]:
    """Checks a requested destination against the mission's ``bounds`` (xmin, ymin, xmax,
    ymax) and the map's :class:`CostMap` (None before the first map): (True, '') or
    (False, the reason). Unknown cells are accepted (planned optimistically)."""
    if isinstance(x, bool) or isinstance(y, bool):
        return False, 'not numbers: x_f=%r, y_f=%r' % (x, y)
    try:
        fx, fy = float(x), float(y)
    except (TypeError, ValueError):
        return False, 'not numbers: x_f=%r, y_f=%r' % (x, y)
    if not (math.isfinite(fx) and math.isfinite(fy)):
        return False, 'not finite: x_f=%r, y_f=%r' % (x, y)
    if bounds is not None and not (bounds[0] <= fx <= bounds[2] and bounds[1] <= fy <= bounds[3]):
        return False, '(%.2f, %.2f) is outside the mission bounds %s' % (fx, fy, list(bounds))
    if costmap is not None:
        state = costmap.state_at(fx, fy)
        if state == 'occupied':
            return False, '(%.2f, %.2f) is on an occupied cell of the map' % (fx, fy)
        if state == 'inflated':
            return False, ('(%.2f, %.2f) is %.2f m from an obstacle of the map, closer than the '
                           'robot radius + margin %.2f m' % (
                               fx, fy, costmap.clearance[costmap.cell(fx, fy)],
                               costmap.p.robot_radius + costmap.p.margin))
    return True, ''


class Mission:
    """Rooms in order, markers, the user's areas, home. Feed it with :meth:`step`.

    ``phase`` is ``'goto'`` (driving to ``area``), ``'explore'``, ``'return'`` (driving
    home) or ``'finished'``. ``events`` collects lines for the node to log."""

    def __init__(self, world, params: MissionParams = None, nav_params: NavParams = None,
                 explore_params: ExploreParams = None, rng: np.random.Generator = None):
        self.world = world
        self.p = params or MissionParams()
        self.explore_params = explore_params or ExploreParams()
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.nav = Navigator(nav_params or NavParams(), self.rng, bounds=world.bounds)
        self.events: List[str] = []
        self.queue: List[Area] = []
        for name in self.p.rooms:
            try:
                r = world.room(name)
            except KeyError as e:
                self.events.append('skipping room %r: %s' % (name, e.args[0]))
                continue
            self.queue.append(Area(r.name, r.reference[0], r.reference[1], tuple(r.bounds)))
        self.home = Area('start', world.start[0], world.start[1], None, 'start')
        self.area: Optional[Area] = None
        self.phase = 'idle'
        self.explorer: Optional[Explorer] = None
        self.markers: List[dict] = []
        self.found = False
        self.visited: List[dict] = []
        self.home_reached = False
        self.t_start = None
        self.t_end = None
        self._home_tries = 0
        self._user_areas = 0
        self._visit = None
        self._pose = None                # the last pose given to step
        self.bounds = tuple(world.bounds)   # the mission's bounds (the world file's ``bounds``)
        ep = self.explore_params
        self.coverage = ViewCoverage(0.1, ep.view_range, ep.camera_half_fov)

    # ------------------------------------------------------------ queries
    @property
    def finished(self) -> bool:
        return self.phase == 'finished'

    @property
    def destination(self) -> Optional[Tuple[float, float]]:
        """The area being driven to or explored (what /x_f, /y_f hold)."""
        a = self.home if self.phase in ('return', 'finished') else self.area
        return None if a is None else (a.x, a.y)

    @property
    def goal(self) -> Optional[Tuple[float, float]]:
        """Where the potential field pulls right now (an escape or a 1 m step goal too)."""
        return self.nav.target

    @property
    def costmap(self) -> Optional[CostMap]:
        """The planning grid of the latest map (None before the first one)."""
        return self.nav.planner.costmap if self.nav.planner is not None else None

    # ------------------------------------------------------------ inputs
    def set_map(self, data: np.ndarray, resolution: float, origin: Sequence[float],
                t: float = 0.0) -> None:
        """The latest SLAM map (values as nav_msgs/OccupancyGrid, map frame)."""
        self.nav.set_map(data, resolution, origin, t)

    def on_marker(self, t: float, text: str, pose: Optional[Sequence[float]]) -> None:
        """A decoded QR symbol ``text`` seen at sim time ``t`` from robot ``pose``."""
        text = str(text).strip()
        if not text:
            return
        if any(m['id'] == text for m in self.markers):
            return
        x, y = (float(pose[0]), float(pose[1])) if pose is not None else (math.nan, math.nan)
        area = self.area.name if self.area is not None and self.phase in ('goto', 'explore') else ''
        self.markers.append({'id': text, 'x': x, 'y': y, 't': float(t), 'area': area})
        wanted = text == self.p.wanted_marker
        self.events.append('marker %r seen at t=%.1f s from (%.2f, %.2f)%s' % (
            text, t, x, y, ': the wanted one' if wanted else ''))
        if wanted and not self.found:
            self.found = True
            if self.phase in ('goto', 'explore', 'idle'):
                self._end_visit(t, 'found %s' % text)
                self.queue = []
                self._go_home(t, 'wanted marker %r found' % text)
        elif (not wanted and self.p.next_room_on_marker and self.area is not None
              and self.area.kind in ('room', 'user')
              and (self.phase == 'explore'
                   or (self.phase == 'goto' and self._in_area(pose)))):
            # found in the room (exploring it, or already inside it on the way to its
            # reference point): the room's marker is listed, the room is done
            self._end_visit(t, 'found %s (not the wanted one)' % text)
            self.events.append('%s: marker %r listed, on to the next area' % (self.area.name, text))
            self._next_area(t)

    def _in_area(self, pose) -> bool:
        """True when ``pose`` lies inside the bounds of the area being driven to."""
        b = self.area.bounds if self.area is not None else None
        return (b is not None and pose is not None
                and b[0] <= pose[0] <= b[2] and b[1] <= pose[1] <= b[3])

    def request_area(self, t: float, x, y) -> Tuple[bool, str]:
        """A user's new destination: explored next, then the mission goes on."""
        ok, why = validate_goal(self.costmap, self.bounds, x, y)
        if not ok:
            return False, why
        if self.finished:
            return False, 'the mission is finished'
        x, y = float(x), float(y)
        room = self.world.room_at(x, y)
        bounds = tuple(room.bounds) if room is not None else None
        if self.phase == 'goto' and self.area is not None and self.area.kind == 'user':
            # not there yet: the user changed their mind, or set /x_f and /y_f one
            # after the other; the same area moves, no new one
            a = self.area
            a.x, a.y, a.bounds = x, y, bounds
            self._visit['x'], self._visit['y'] = x, y
            self._drive_to(t, x, y)
            self.events.append('%s moved to (%.2f, %.2f)' % (a.name, x, y))
            return True, ''
        self._user_areas += 1
        area = Area('user_area_%d' % self._user_areas, x, y, bounds, 'user')
        if self.phase in ('goto', 'explore') and self.area is not None:
            interrupted = self.area
            self._end_visit(t, 'interrupted by the user')
            if interrupted.kind == 'room':
                self.queue.insert(0, interrupted)       # started again afterwards
        self.queue.insert(0, area)
        self._home_tries = 0
        self.events.append('user area (%.2f, %.2f)%s: explored next' % (
            x, y, ' in %s' % room.name if room is not None else ''))
        self._next_area(t)
        return True, ''

    # ------------------------------------------------------------ sequencing
    def _go_home(self, t: float, why: str) -> None:
        self.phase = 'return'
        self.area = None
        self.explorer = None
        self._home_tries += 1
        self.events.append('%s: going back to the start (%.2f, %.2f)' % (
            why, self.home.x, self.home.y))
        self._drive_to(t, self.home.x, self.home.y)

    def _next_area(self, t: float) -> None:
        self.explorer = None
        if not self.queue:
            self._go_home(t, 'wanted marker found' if self.found else 'every room explored')
            return
        self.area = self.queue.pop(0)
        self.phase = 'goto'
        self._visit = {'name': self.area.name, 'x': self.area.x, 'y': self.area.y,
                       't_start': float(t), 'result': ''}
        self.visited.append(self._visit)
        self.events.append('going to %s (%.2f, %.2f)' % (self.area.name, self.area.x, self.area.y))
        self._drive_to(t, self.area.x, self.area.y)

    def _drive_to(self, t: float, x: float, y: float) -> None:
        """Sets the navigator's goal to (x, y) (it plans the way on the map)."""
        self.nav.set_goal((float(x), float(y)), t)

    def _nav_step(self, t: float, pose, scan) -> Command:
        """The navigator's step towards the destination."""
        cmd = self.nav.step(t, pose, scan)
        self._drain_nav()
        return cmd

    def _end_visit(self, t: float, result: str) -> None:
        if self._visit is not None and not self._visit['result']:
            self._visit['result'] = result
            self._visit['t_end'] = float(t)
            if self.explorer is not None:
                self._visit['cycles'] = self.explorer.cycles
        self._visit = None

    def _explore(self, t: float, how: str) -> None:
        self.phase = 'explore'
        a = self.area
        self.explorer = Explorer(self.nav, self.explore_params, self.rng, a.bounds, a.name)
        self.events.append('%s %s' % (a.name, how))

    def step(self, t: float, pose: Sequence[float], scan: Scan) -> Command:
        """One planning step at sim time ``t`` (s) from robot ``pose`` (x, y, yaw)."""
        self._pose = (float(pose[0]), float(pose[1]))
        if scan is not None:
            self.coverage.mark(pose, scan)
        if self.t_start is None:
            self.t_start = t
            # home is where the robot starts (the world's start pose unless it was
            # placed elsewhere): the report's robot "returns to its starting position"
            self.home = Area('start', float(pose[0]), float(pose[1]), None, 'start')
            self.events.append('mission: rooms %s, wanted marker %r' % (
                [a.name for a in self.queue], self.p.wanted_marker))
            if self.phase == 'idle':
                self._next_area(t)
        if self.phase == 'finished':
            return Command(stay_still=True)
        if self.phase == 'goto':
            cmd = self._nav_step(t, pose, scan)
            if self.nav.status == 'reached':
                self._explore(t, 'reached')
                return Command(stay_still=True)
            if self.nav.status == 'failed':
                a = self.area
                if a.bounds is not None and (a.bounds[0] <= pose[0] <= a.bounds[2]
                                             and a.bounds[1] <= pose[1] <= a.bounds[3]):
                    self._explore(t, 'reference point not reached: exploring from here')
                elif a.bounds is None and math.hypot(a.x - pose[0], a.y - pose[1]) < 1.5:
                    self._explore(t, 'not reached: exploring from here')
                else:
                    self.events.append('%s unreachable from (%.2f, %.2f): skipped' % (
                        a.name, pose[0], pose[1]))
                    self._end_visit(t, 'unreachable')
                    self._next_area(t)
                return Command(stay_still=True)
            return cmd
        if self.phase == 'explore':
            cmd = self.explorer.step(t, pose, scan)
            self._drain_nav()
            self.events.extend(self.explorer.events)
            self.explorer.events = []
            if self.explorer.done:
                if (self.p.frontiers and not isinstance(self.explorer, FrontierExplorer)
                        and self.nav.has_map and self.area.bounds is not None):
                    self.events.append('%s: routine over (%s) without its marker: exploring its '
                                       'frontiers' % (self.area.name, self.explorer.reason))
                    self.explorer = FrontierExplorer(self.nav, self.explore_params,
                                                     self.area.bounds, self.area.name,
                                                     cycles=self.explorer.cycles,
                                                     coverage=self.coverage)
                    return Command(stay_still=True)
                self._end_visit(t, 'explored (%s)' % self.explorer.reason)
                self._next_area(t)
                return Command(stay_still=True)
            return cmd
        if self.phase == 'return':
            cmd = self._nav_step(t, pose, scan)
            if self.nav.status == 'reached':
                self.home_reached = True
                return self._finish(t, 'back at the start (%.2f, %.2f)' % (pose[0], pose[1]))
            if self.nav.status == 'failed':
                if self._home_tries < self.p.home_attempts:
                    self._go_home(t, 'start not reached yet')
                else:
                    return self._finish(t, 'gave up reaching the start: stopped at (%.2f, %.2f)'
                                        % (pose[0], pose[1]))
            return cmd
        raise RuntimeError('unknown mission phase %r' % self.phase)

    def _drain_nav(self) -> None:
        self.events.extend(self.nav.log)
        self.nav.log = []

    def _finish(self, t: float, why: str) -> Command:
        self.phase = 'finished'
        self.t_end = t
        self.nav.set_goal(None)
        self.events.append('mission finished: %s' % why)
        return Command(stay_still=True)

    def result(self, outcome: Optional[str] = None) -> dict:
        """The mission's summary: outcome, rooms visited in order, markers found, times.

        ``outcome`` overrides the computed one ('interrupted' when the node is stopped
        before the end)."""
        if outcome is None:
            outcome = ('found' if self.found else 'not_found') if self.finished else 'unfinished'
        return {
            'outcome': outcome,
            'wanted_marker': self.p.wanted_marker,
            'found': self.found,
            'home_reached': self.home_reached,
            'rooms_visited': [dict(v) for v in self.visited],
            'markers': [dict(m) for m in self.markers],
            't_start': self.t_start,
            't_end': self.t_end,
        }


class GotoMission:
    """Just drive: to the destination given, then to each new one (no exploration).

    The planner node's ``~mode goto``: the same interface as :class:`Mission`, for
    sending the robot somewhere with the potential field (and its local-minimum
    escapes) and for the planner's integration tests. Never finishes by itself."""

    def __init__(self, world, goal: Optional[Sequence[float]] = None,
                 nav_params: NavParams = None, rng: np.random.Generator = None):
        self.world = world
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.nav = Navigator(nav_params or NavParams(), self.rng, bounds=world.bounds)
        self.bounds = tuple(world.bounds)
        self.events: List[str] = []
        self.markers: List[dict] = []
        self.reached: List[dict] = []
        self.phase = 'idle'
        self.area = None
        self._dest = None
        self._pending = None if goal is None else (float(goal[0]), float(goal[1]))
        self.t_start = None

    finished = False

    @property
    def destination(self):
        return self._dest

    @property
    def goal(self):
        return self.nav.target

    def set_map(self, data: np.ndarray, resolution: float, origin: Sequence[float],
                t: float = 0.0) -> None:
        """The latest SLAM map (values as nav_msgs/OccupancyGrid, map frame)."""
        self.nav.set_map(data, resolution, origin, t)

    def request_area(self, t: float, x, y) -> Tuple[bool, str]:
        """A new destination, checked as :func:`validate_goal` does."""
        ok, why = validate_goal(self.nav.planner.costmap if self.nav.planner else None,
                                self.bounds, x, y)
        if not ok:
            return False, why
        self._pending = (float(x), float(y))
        return True, ''

    def on_marker(self, t: float, text: str, pose) -> None:
        """Markers are only recorded."""
        text = str(text).strip()
        if text and not any(m['id'] == text for m in self.markers):
            self.markers.append({'id': text, 't': float(t),
                                 'x': float(pose[0]) if pose else math.nan,
                                 'y': float(pose[1]) if pose else math.nan, 'area': ''})
            self.events.append('marker %r seen at t=%.1f s' % (text, t))

    def step(self, t: float, pose: Sequence[float], scan: Scan) -> Command:
        """Drives to the destination; stays still once there."""
        self._pose = (float(pose[0]), float(pose[1]))
        if self.t_start is None:
            self.t_start = t
            # home is where the robot starts (the world's start pose unless it was
            # placed elsewhere): the report's robot "returns to its starting position"
            self.home = Area('start', float(pose[0]), float(pose[1]), None, 'start')
        if self._pending is not None:
            self._dest, self._pending = self._pending, None
            self.nav.set_goal(self._dest, t)
            self.phase = 'goto'
            self._t_goal = t
            self.events.append('going to (%.2f, %.2f)' % self._dest)
        if self._dest is None:
            return Command(stay_still=True)
        was = self.nav.status
        cmd = self.nav.step(t, pose, scan)
        self.events.extend(self.nav.log)
        self.nav.log = []
        if self.nav.status != was and self.nav.status in ('reached', 'failed'):
            self.phase = self.nav.status
            self.reached.append({'x': self._dest[0], 'y': self._dest[1],
                                 'result': self.nav.status, 't': float(t),
                                 'duration': float(t - self._t_goal),
                                 'escapes': self.nav.escapes})
            self.events.append('goal (%.2f, %.2f) %s after %.1f s, %d escapes, robot at '
                               '(%.2f, %.2f)' % (self._dest[0], self._dest[1], self.nav.status,
                                                 t - self._t_goal, self.nav.escapes,
                                                 pose[0], pose[1]))
        return cmd

    def result(self, outcome: Optional[str] = None) -> dict:
        """What was driven to, and how it went."""
        return {'outcome': outcome or 'goto', 'goals': [dict(g) for g in self.reached],
                'markers': [dict(m) for m in self.markers], 't_start': self.t_start}
