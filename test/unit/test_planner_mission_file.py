"""The mission file (planning/mission_file.py): rooms, bounds, start, order and wanted
marker without a world file; the planner's mission given it drives as with the world."""
import glob
import os
import sys

import numpy as np
import pytest
import yaml

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from planner_sim import run_mission  # noqa: E402

from progetto_esame.common.world import WorldFileError, load_world  # noqa: E402
from progetto_esame.planning.config import PlannerNodeParams  # noqa: E402
from progetto_esame.planning.mission import Mission, MissionParams  # noqa: E402
from progetto_esame.planning.mission_file import MissionFileError, load_mission, parse_mission  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
WORLDS = os.path.join(HERE, '..', 'worlds')
MISSIONS = sorted(glob.glob(os.path.join(WORLDS, 'missions', '*.yaml')))
MINIMAL = {'bounds': [0, 0, 4, 3], 'start': {'x': 0.5, 'y': 0.5},
           'rooms': [{'name': 'a', 'reference': [1, 1], 'bounds': [0, 0, 2, 3]},
                     {'name': 'b', 'reference': [3, 1], 'bounds': [2, 0, 4, 3]}]}


def test_every_test_world_has_its_mission_file():
    worlds = sorted(glob.glob(os.path.join(WORLDS, '*.yaml')))
    assert len(MISSIONS) == len(worlds) >= 8
    for w in worlds:
        assert os.path.exists(os.path.join(WORLDS, 'missions', os.path.basename(w)))


@pytest.mark.parametrize('path', MISSIONS, ids=[os.path.basename(p) for p in MISSIONS])
def test_mission_file_has_the_worlds_rooms_and_mission_and_no_geometry(path):
    mf = load_mission(path)
    world_path = os.path.join(WORLDS, os.path.basename(path))
    world = load_world(world_path)
    with open(world_path) as f:
        spec = yaml.safe_load(f)['mission']
    assert mf.world.bounds == world.bounds and mf.world.start == world.start
    assert [(r.name, r.reference, r.bounds) for r in mf.world.rooms] == \
        [(r.name, r.reference, r.bounds) for r in world.rooms]
    assert mf.order == spec['rooms'] and mf.wanted_marker == spec['wanted_marker']
    assert not mf.world.walls and not mf.world.obstacles and not mf.world.markers
    assert all(not r.doors for r in mf.world.rooms)


def test_order_defaults_to_every_room_and_marker_to_id1():
    mf = parse_mission(dict(MINIMAL))
    assert mf.order == ['a', 'b'] and mf.wanted_marker == 'id1'
    assert mf.world.room_at(3.0, 2.0).name == 'b'


@pytest.mark.parametrize('change, words', [
    ({'order': ['a', 'kitchen']}, "room 'kitchen'"),
    ({'order': []}, 'order must be a non-empty list'),
    ({'wanted_marker': ''}, 'wanted_marker'),
    ({'walls': []}, 'unknown key(s) walls'),
    ({'rooms': []}, 'at least one room'),
    ({'bounds': None}, "missing 'bounds'"),
    ({'bounds': [0, 0, 4, float('nan')]}, 'bounds'),
    ({'rooms': [{'name': 'a', 'reference': [9, 1], 'bounds': [0, 0, 2, 3]}]},
     'outside the world bounds'),
])
def test_bad_mission_file_is_refused_naming_the_file_and_the_problem(change, words):
    data = dict(MINIMAL, **change)
    with pytest.raises(MissionFileError) as e:
        parse_mission(data, 'my_mission.yaml')
    assert 'mission file my_mission.yaml' in str(e.value) and words in str(e.value)
    assert isinstance(e.value, WorldFileError)      # the node's one except clause


def test_unreadable_or_non_yaml_mission_file(tmp_path):
    with pytest.raises(MissionFileError, match='cannot be read'):
        load_mission(str(tmp_path / 'missing.yaml'))
    bad = tmp_path / 'bad.yaml'
    bad.write_text('rooms: [a, : b\n')
    with pytest.raises(MissionFileError, match='not valid yaml'):
        load_mission(str(bad))


def test_node_parameter_defaults_to_no_mission_file():
    p = PlannerNodeParams()
    p.validate()
    assert p.mission_file == ''


def test_mission_from_the_mission_file_drives_as_from_the_world_file():
    """doorway_080's mission from its world file and from its mission file (the kinematic
    robot sees the true world in both): same events, same path, sample for sample."""
    world = load_world(os.path.join(WORLDS, 'doorway_080.yaml'))
    mf = load_mission(os.path.join(WORLDS, 'missions', 'doorway_080.yaml'))
    runs = []
    for given, rooms, wanted in ((world, ['east'], 'id1'), (mf.world, mf.order, mf.wanted_marker)):
        m = Mission(given, MissionParams(rooms=list(rooms), wanted_marker=wanted),
                    rng=np.random.default_rng(2))
        robot, _ = run_mission(world, m, t_max=200.0)
        runs.append((list(m.events), np.array(robot.path), m.found))
    assert runs[0][0] == runs[1][0]
    assert np.array_equal(runs[0][1], runs[1][1])
    assert len(runs[0][1]) > 1000


def test_report_mission_file_matches_the_default_world_and_mission_yaml():
    config = os.path.join(HERE, '..', '..', 'config')
    mf = load_mission(os.path.join(config, 'mission_report.yaml'))
    world = load_world(os.path.join(config, 'world.yaml'))
    with open(os.path.join(config, 'mission.yaml')) as f:
        mission = yaml.safe_load(f)
    assert mf.world.bounds == world.bounds and mf.world.start == world.start
    assert [(r.name, r.reference, r.bounds) for r in mf.world.rooms] == \
        [(r.name, r.reference, r.bounds) for r in world.rooms]
    assert mf.order == mission['rooms'] and mf.wanted_marker == mission['wanted_marker']
