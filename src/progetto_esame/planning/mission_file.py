"""The mission as its own yaml file: what the planner is told, and no world file at all.

A mission file (``~mission_file``, mission.launch ``mission:=``) gives the planner the
report's mission input and nothing of the building::

    name: doorway_080               # optional, for the logs
    bounds: [-0.5, -0.5, 8.5, 5.5]  # xmin, ymin, xmax, ymax (m): the mission's bounds
    start: {x: 1.2, y: 4.0, yaw: 0.0}   # home (m, rad): where the robot starts
    rooms:                          # every room the mission may name
    - {name: west, reference: [2.0, 2.5], bounds: [0, 0, 4, 5]}
    - {name: east, reference: [6.0, 2.5], bounds: [4, 0, 8, 5]}
    order: [east]                   # the rooms to explore, in order (default: all, as listed)
    wanted_marker: id1              # the QR text that ends the exploration

It is read into a :class:`~progetto_esame.common.world.World` with no walls, obstacles
or markers (the planner's ``world``: rooms, bounds, start), by the world file's own
parser, so a room has the same schema and checks in both. Without a mission file the
planner reads the rooms from the world file (``~world``), as before.
"""
from dataclasses import dataclass
from typing import Any, List

import yaml

from ..common.world import World, WorldFileError, parse_world

__all__ = ['MissionFile', 'MissionFileError', 'parse_mission', 'load_mission']

_KEYS = {'name', 'bounds', 'start', 'rooms', 'order', 'wanted_marker'}


class MissionFileError(WorldFileError):
    """A mission file is missing or malformed; the message names the file and the problem."""

    def __init__(self, path, problem):
        super().__init__(path, problem)
        self.args = ('mission file %s: %s' % (path, problem),)


@dataclass
class MissionFile:
    """A mission file read: ``world`` (rooms, bounds, start; no solids), the room
    ``order`` and the ``wanted_marker``."""
    world: World
    order: List[str]
    wanted_marker: str


def parse_mission(data: Any, path: str = '<string>') -> MissionFile:
    """A mission file's content (module doc) checked and read; WorldFileError naming
    the file and the problem otherwise (:class:`MissionFileError`)."""
    if not isinstance(data, dict):
        raise MissionFileError(path, 'a mission file is a mapping (bounds, start, rooms, ...)')
    unknown = set(data) - _KEYS
    if unknown:
        raise MissionFileError(path, 'unknown key(s) %s (a mission file has %s)'
                             % (', '.join(sorted(unknown)), ', '.join(sorted(_KEYS))))
    if not data.get('rooms'):
        raise MissionFileError(path, 'rooms: at least one room (name, reference, bounds)')
    spec = {'name': str(data.get('name', path)), 'bounds': data.get('bounds'),
            'start': data.get('start'), 'walls': [], 'rooms': data['rooms']}
    for key in ('bounds', 'start'):
        if spec[key] is None:
            raise MissionFileError(path, 'missing %r' % key)
    try:
        world = parse_world(spec, path)
    except MissionFileError:
        raise
    except WorldFileError as e:
        raise MissionFileError(path, e.problem) from None
    names = [r.name for r in world.rooms]
    order = data.get('order', names)
    if not (isinstance(order, list) and order and all(isinstance(r, str) for r in order)):
        raise MissionFileError(path, 'order must be a non-empty list of room names, got %r'
                             % (order,))
    for r in order:
        if r not in names:
            raise MissionFileError(path, 'order names room %r, not one of the rooms (%s)'
                                 % (r, ', '.join(names)))
    wanted = data.get('wanted_marker', 'id1')
    if not isinstance(wanted, str) or not wanted:
        raise MissionFileError(path, 'wanted_marker must be a non-empty string, got %r' % (wanted,))
    return MissionFile(world, list(order), wanted)


def load_mission(path: str) -> MissionFile:
    """The mission file at ``path`` (module doc); MissionFileError if it cannot be read
    or is not valid."""
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except OSError as e:
        raise MissionFileError(path, 'cannot be read: %s' % e.strerror)
    except yaml.YAMLError as e:
        raise MissionFileError(path, 'not valid yaml: %s' % e)
    return parse_mission(data, path)
