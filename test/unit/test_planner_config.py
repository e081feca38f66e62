"""The planner node's one parameter dataclass (defaults from the library, validate())."""
import pytest

from progetto_esame.common.params import ParamError, fill_params
from progetto_esame.planning.config import PlannerNodeParams
from progetto_esame.planning.exploration import ExploreParams
from progetto_esame.planning.mission import MissionParams
from progetto_esame.planning.navigator import NavParams
from progetto_esame.planning.potential_field import FieldParams


def lookup(d):
    from progetto_esame.common.params import MISSING
    return lambda name: d.get(name, MISSING)


def test_defaults_are_the_libraries():
    p = fill_params(PlannerNodeParams, lookup({}))
    nav, explore, mission = p.parts()
    assert nav.field == FieldParams() and explore == ExploreParams() and mission == MissionParams()
    assert nav == NavParams()
    assert (p.k_a, p.k_r, p.eta_0, p.gamma, p.max_run) == (20.0, 4.0, 1.2, 2.0, 20)


def test_values_reach_the_parts():
    p = fill_params(PlannerNodeParams, lookup({'k_a': 25, 'lookahead': 0.6, 'rooms': 'room1, room2',
                                               'step': 0.8, 'wanted_marker': 'id2'}))
    nav, explore, mission = p.parts()
    assert nav.field.k_a == 25.0 and nav.planner.lookahead == 0.6 and explore.step == 0.8
    assert mission.rooms == ['room1', 'room2'] and mission.wanted_marker == 'id2'


@pytest.mark.parametrize('name, value, why', [
    ('eta_0', -1.0, 'eta_0'), ('k_a', float('nan'), 'k_a'), ('gamma', 0.5, 'gamma'),
    ('max_run', 0, 'max_run'), ('mode', 'fly', 'mode'), ('rooms', [1, 2], 'rooms'),
    ('unknown_cost', 0.5, 'unknown_cost'), ('eta_min', 2.0, 'eta_min'), ('k_r', 'x', 'k_r')])
def test_bad_values_name_the_parameter(name, value, why):
    with pytest.raises(ParamError, match=why):
        fill_params(PlannerNodeParams, lookup({name: value}))
