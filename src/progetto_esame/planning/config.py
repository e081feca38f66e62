"""The planner node's parameters: ONE flat dataclass, its defaults taken from the library's.

:data:`PlannerNodeParams` has a field for every number of the potential field
(:class:`FieldParams`), the navigator (:class:`NavParams`), the global planner
(:class:`PlannerParams`), the exploration (:class:`ExploreParams`) and the mission
(:class:`MissionParams`), plus the node's own; the defaults are written once, in
those classes (the report's values). :meth:`PlannerNodeParams.validate` checks every
value (common/params.py policy) and :meth:`parts` builds the library's objects.
"""
import dataclasses
import math

from ..common.params import ParamError, require_choice, require_int, require_number
from .exploration import ExploreParams
from .global_planner import PlannerParams
from .mission import MissionParams
from .navigator import NavParams
from .potential_field import FieldParams

__all__ = ['PlannerNodeParams', 'NODE_FIELDS']

_PARTS = (FieldParams, NavParams, PlannerParams, ExploreParams, MissionParams)

#: the node's own parameters: (name, type, default)
NODE_FIELDS = [
    ('mode', str, 'mission'),            # mission | goto
    ('seed', int, 0),
    ('map_frame', str, 'map'),
    ('odom_frame', str, 'odom'),
    ('odom_timeout', float, 1.0),        # s: older odometry at a scan stops the robot
    ('odom_wait', float, 0.2),           # wall s a scan waits for the odometry at its stamp
    # s of sim time the planner acts on the SLAM's outputs after their stamps: the map
    # -> odom looked up at (scan stamp - slam_latency), a /map applied at the first scan
    # that late. 0: the newest of each as it arrives. With the lockstep (mission.launch)
    # a fixed latency makes what the planner knows at each scan the same on any machine
    ('slam_latency', float, 0.0),
    #   with slam_latency > 0 both come from slam_gmapping's per-scan ~scan_state (the
    #   newest at or before that instant, waited for until it is in) and the /map it
    #   names; it must be at least the scan period (0.025 s)
    # s of sim time after its frame's stamp a QR verdict (the QR node's ~verdict, one
    # per frame) is acted on, waited for until it is in; 0: qr_data as it arrives. It
    # must exceed the camera's latency (0.1 s) plus its frame period (0.5 s at 2 Hz)
    ('qr_latency', float, 0.0),
    ('input_wait', float, 5.0),          # wall s a scan waits for a stamped input, then warns
    ('param_poll', float, 0.1),          # s (wall) between looks at /x_f, /y_f
    ('param_settle', float, 0.7),        # s (wall) a new /x_f, /y_f must stand still
    ('force_arrow_scale', float, 0.05),  # m per m/s^2 of the ~force arrow
    ('goal_period', float, 0.1),         # s (sim, from the scans' stamps) between ~goal markers
    ('exit_when_done', bool, True),
    ('map_folder', str, ''),
    ('map_name', str, 'map'),
    # a mission file (planning/mission_file.py: rooms, bounds, start, room order, wanted
    # marker): the planner then reads no world file; empty: the rooms from ~world
    ('mission_file', str, ''),
]


def _fields():
    out, seen = [], set()
    for cls in _PARTS:
        for f in dataclasses.fields(cls):
            if dataclasses.is_dataclass(f.type) or f.name in ('field', 'planner') or f.name in seen:
                continue
            seen.add(f.name)
            if f.default_factory is not dataclasses.MISSING:
                out.append((f.name, f.type, dataclasses.field(default_factory=f.default_factory)))
            else:
                out.append((f.name, f.type, dataclasses.field(default=f.default)))
    for name, tp, default in NODE_FIELDS:
        out.append((name, tp, dataclasses.field(default=default)))
    return out


_POSITIVE = {'k_a', 'attractive_switch', 'k_r', 'eta_0', 'gamma', 'goal_tolerance', 'stuck_window',
             'escape_time', 'step', 'obstacle_distance', 'spin_acc', 'spin_timeout', 'step_timeout',
             'time_budget', 'plan_resolution', 'robot_radius', 'clearance_soft', 'lookahead',
             'unknown_cost', 'eta_min', 'eta_clearance_factor', 'frontier_timeout',
             'param_poll', 'odom_timeout', 'goal_period', 'escape_tolerance', 'align_done'}


def _validate(self):
    """ParamError naming the parameter, its value and the allowed range."""
    for f in dataclasses.fields(self):
        v = getattr(self, f.name)
        if f.type in (float, 'float'):
            require_number(self, f.name, 0.0, lo_open=f.name in _POSITIVE)
        elif f.type in (int, 'int') and f.name != 'seed':
            require_int(self, f.name, 0)
        elif f.name == 'rooms':
            if isinstance(v, str):
                self.rooms = [r.strip() for r in v.replace(',', ' ').split()]
            elif not (isinstance(v, (list, tuple)) and all(isinstance(r, str) for r in v)):
                raise ParamError('rooms must be a list of room names, got %r' % (v,))
            else:
                self.rooms = list(v)
    require_number(self, 'gamma', 1.0)
    require_int(self, 'max_run', 1)
    require_number(self, 'unknown_cost', 1.0)
    require_number(self, 'eta_min', 0.0, self.eta_0, lo_open=True)
    require_int(self, 'occupied_threshold', 1, 100)
    require_int(self, 'free_threshold', 0, self.occupied_threshold)
    require_choice(self, 'mode', ('mission', 'goto'))
    if not math.isfinite(self.seed):
        raise ParamError('seed must be an integer, got %r' % self.seed)


def _parts(self):
    """(NavParams with its FieldParams and PlannerParams, ExploreParams, MissionParams)."""
    def make(cls):
        return cls(**{f.name: getattr(self, f.name) for f in dataclasses.fields(cls)
                      if f.name not in ('field', 'planner')})
    nav = make(NavParams)
    nav.field = make(FieldParams)
    nav.planner = make(PlannerParams)
    return nav, make(ExploreParams), make(MissionParams)


PlannerNodeParams = dataclasses.make_dataclass(
    'PlannerNodeParams', _fields(), namespace={'validate': _validate, 'parts': _parts,
                                                '__doc__': 'Every parameter of the planner node.'})
PlannerNodeParams.__module__ = __name__
