"""The mission of the report, as a sequencer fed with poses, scans and markers (no ROS).

The robot visits the rooms in order (default room 3, room 2, room 1, as in the
report's run): it drives to each room's reference point with the potential field
(escaping local minima) and runs the exploration routine there. Every marker seen is
recorded with where the robot was; the wanted one ends the exploration at once,
another one found in a room (exploring it, or inside it on the way to its reference
point) ends that room (the report: "otherwise adds the marker to the list and proceeds
to the next room"). Rooms are left and entered through their doors when the world
file gives them (:func:`route_through_doors`). When it is found, or every room is explored, the
robot drives back to its start and the mission is finished (the node then saves the map).

A user may send the robot to another area at any time (:meth:`Mission.request_area`,
the node's ``rosparam set /x_f`` ``/y_f``): that area is driven to and explored next,
then the interrupted room is started again and the mission goes on. A new request
while still driving to the user's area moves that area (setting /x_f, then /y_f,
gives one area, not two). Goals that are
not finite numbers, lie outside the world or inside a known wall or obstacle are
refused with the reason (:func:`validate_goal`).
"""
import math
from dataclasses import dataclass, field
from typing import List, Optional, Sequence, Tuple

import numpy as np

from ..common.world import distance_to_solids
from .exploration import ExploreParams, Explorer
from .navigator import Navigator, NavParams
from .potential_field import Command, Scan

__all__ = ['Area', 'MissionParams', 'Mission', 'GotoMission', 'validate_goal',
           'route_through_doors']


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
    goal_clearance: float = 0.25      # m: goals closer than this to a known solid are refused
    home_attempts: int = 3            # drives home (each with its escapes) before giving up
    # the report: a marker that is not the wanted one is added to the list and the
    # robot proceeds to the next room (False: explore the room to its end anyway)
    next_room_on_marker: bool = True
    # leave a room and enter the next one through their doors (the world file's
    # rooms[].doors): pulled straight at a goal behind a wall the field holds the
    # robot in a corner; measured on the kinematic robot, room 3 -> room 2 takes
    # 120 s through the door and 730 s (4 escapes) straight
    use_doors: bool = True
    via_tolerance: float = 0.4        # m: a door counts as passed this close


def validate_goal(world, x, y, clearance: float = 0.25) -> Tuple[bool, str]:
    """Checks a requested destination: (True, '') or (False, the reason)."""
    try:
        fx, fy = float(x), float(y)
    except (TypeError, ValueError):
        return False, 'not numbers: x_f=%r, y_f=%r' % (x, y)
    if isinstance(x, bool) or isinstance(y, bool):
        return False, 'not numbers: x_f=%r, y_f=%r' % (x, y)
    if not (math.isfinite(fx) and math.isfinite(fy)):
        return False, 'not finite: x_f=%r, y_f=%r' % (x, y)
    if not world.inside(fx, fy):
        return False, '(%.2f, %.2f) is outside the world %s, bounds %s' % (
            fx, fy, world.name, list(world.bounds))
    d = distance_to_solids(world, fx, fy)
    if d < clearance:
        return False, '(%.2f, %.2f) is %s a wall or obstacle' % (
            fx, fy, 'inside' if d == 0.0 else '%.2f m from' % d)
    return True, ''


def route_through_doors(world, start: Sequence[float], goal: Sequence[float],
                        tolerance: float = 0.4) -> List[Tuple[float, float]]:
    """The doors to drive through from ``start`` to ``goal`` (x, y): out of the room
    the robot is in, into the goal's room, each the one on the shortest way; none in
    the same room or where the rooms have no doors. Doors closer than ``tolerance``
    (m) to the start or the goal are left out."""
    sx, sy, gx, gy = float(start[0]), float(start[1]), float(goal[0]), float(goal[1])
    here, there = world.room_at(sx, sy), world.room_at(gx, gy)
    vias: List[Tuple[float, float]] = []
    pos = (sx, sy)

    def best(doors, frm):
        return min(doors, key=lambda d: math.hypot(d[0] - frm[0], d[1] - frm[1])
                   + math.hypot(gx - d[0], gy - d[1]))
    if here is not None and here is not there and here.doors:
        pos = best(here.doors, pos)
        vias.append(tuple(pos))
    if there is not None and there is not here and there.doors:
        d = tuple(best(there.doors, pos))
        if d not in vias:
            vias.append(d)
    return [v for v in vias if math.hypot(v[0] - sx, v[1] - sy) > tolerance
            and math.hypot(v[0] - gx, v[1] - gy) > tolerance]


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
        self._vias: List[Tuple[float, float]] = []   # doors still to go through
        self._final: Optional[Tuple[float, float]] = None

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

    # ------------------------------------------------------------ inputs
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
        ok, why = validate_goal(self.world, x, y, self.p.goal_clearance)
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
        """Sets the navigator's goal to (x, y), through the doors on the way."""
        self._final = (float(x), float(y))
        self._vias = []
        if self.p.use_doors and self._pose is not None:
            self._vias = route_through_doors(self.world, self._pose, self._final,
                                             self.p.via_tolerance)
        if self._vias:
            self.events.append('through the door%s at %s' % (
                's' if len(self._vias) > 1 else '',
                ', '.join('(%.2f, %.2f)' % v for v in self._vias)))
        self.nav.set_goal(self._vias[0] if self._vias else self._final, t)

    def _pass_doors(self, t: float, pose, force: bool = False) -> bool:
        """Moves on from a door the robot is at (or, ``force``, the navigator is done
        with); True when the goal changed."""
        if not self._vias:
            return False
        v = self._vias[0]
        if not force and math.hypot(v[0] - pose[0], v[1] - pose[1]) > self.p.via_tolerance:
            return False
        if self.nav.status == 'failed':
            self.events.append('door (%.2f, %.2f) not reached: going on' % v)
        self._vias.pop(0)
        self.nav.set_goal(self._vias[0] if self._vias else self._final, t)
        return True

    def _nav_step(self, t: float, pose, scan) -> Command:
        """The navigator's step towards the current door or destination."""
        self._pass_doors(t, pose)
        cmd = self.nav.step(t, pose, scan)
        self._drain_nav()
        if self._vias and self.nav.status in ('reached', 'failed'):
            self._pass_doors(t, pose, force=True)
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
                 nav_params: NavParams = None, rng: np.random.Generator = None,
                 goal_clearance: float = 0.25):
        self.world = world
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.nav = Navigator(nav_params or NavParams(), self.rng, bounds=world.bounds)
        self.goal_clearance = goal_clearance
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

    def request_area(self, t: float, x, y) -> Tuple[bool, str]:
        """A new destination, checked as :func:`validate_goal` does."""
        ok, why = validate_goal(self.world, x, y, self.goal_clearance)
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
