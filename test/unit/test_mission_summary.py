"""tools/mission_summary.py: the progress line printed while the mission runs."""
import importlib.util
import os

import pytest

_PATH = os.path.join(os.path.dirname(__file__), '..', '..', 'tools', 'mission_summary.py')


@pytest.fixture(scope='module')
def tool():
    pytest.importorskip('rospy')
    spec = importlib.util.spec_from_file_location('mission_summary', _PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_progress_line_names_time_rate_room_goal_markers_contacts(tool):
    line = tool.progress_line(123.45, 2.314, 'explore room3 spin', (10.2, 5.9), ['id3'], 0)
    assert line == ('progress: sim  123.5 s (2.31x real time) | explore in room3 (spin), '
                    'goal (10.20, 5.90) | markers id3 | contacts 0')


def test_progress_line_before_the_planner_speaks(tool):
    line = tool.progress_line(0.0, 0.0, '', None, [], None)
    assert 'waiting for the planner, no goal' in line
    assert 'no goal' in line and 'markers none' in line and 'contacts ?' in line
    assert 'return in the corridor (goto)' in tool.progress_line(5.0, 1.0, 'return - goto',
                                                                 None, [], 1)
