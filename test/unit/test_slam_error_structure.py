"""bench/slam_error_structure.py: the relative pose error table of trajectories and odometry."""
import importlib.util
import math
import os

import numpy as np

_PATH = os.path.join(os.path.dirname(__file__), '..', '..', 'bench', 'slam_error_structure.py')
_spec = importlib.util.spec_from_file_location('slam_error_structure', _PATH)
tool = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tool)


def _files(tmp_path):
    # a straight reference; the odometry turns 0.5 deg too far per step, the trajectory
    # (every other reference stamp) is exact
    n = 41
    t = np.arange(n) * 0.5
    ref = np.column_stack([0.5 * np.arange(n), np.zeros(n), np.zeros(n)])
    odo = [np.zeros(3)]
    for _ in range(n - 1):
        x, y, th = odo[-1]
        odo.append(np.array([x + 0.5 * math.cos(th), y + 0.5 * math.sin(th), th + math.radians(0.5)]))
    odo = np.array(odo)
    poses = tmp_path / 'poses.csv'
    with open(poses, 'w') as f:
        f.write('stamp,ref_x,ref_y,ref_theta,odom_x,odom_y,odom_theta\n')
        for k in range(n):
            f.write('%.3f,%f,%f,%f,%f,%f,%f\n' % ((t[k],) + tuple(ref[k]) + tuple(odo[k])))
    traj = tmp_path / 'traj.csv'
    with open(traj, 'w') as f:
        f.write('stamp,x,y,theta\n')
        for k in range(0, n, 2):
            f.write('%.3f,%f,%f,%f\n' % ((t[k] + 0.01,) + tuple(ref[k])))
    return poses, traj


def test_table_rows_for_the_trajectory_and_the_odometry_at_its_stamps(tmp_path, capsys):
    poses, traj = _files(tmp_path)
    assert tool.main(['--poses', str(poses), 'exact=%s' % traj, '--lags', '1', '4']) == 0
    out = capsys.readouterr().out.splitlines()
    rows = [r for r in out if r.startswith('| exact') or r.startswith('| odom')]
    assert len(rows) == 2
    exact = rows[0].split('|')
    assert exact[2].strip() == '21'                     # every other of 41 stamps
    assert exact[3].strip() == '0.000, 0.00' and exact[4].strip() == '0.000, 0.00'
    odo = rows[1].split('|')
    # lag 1 of the trajectory spans 2 odometry steps: 1 deg; lag 4 spans 8: 4 deg
    assert odo[3].strip().endswith('1.00') and odo[4].strip().endswith('4.00')


def test_a_missing_file_is_a_clear_error(tmp_path, capsys):
    assert tool.main(['--poses', str(tmp_path / 'nope.csv'), 'x=%s' % (tmp_path / 'nope2.csv')]) == 2
    assert 'slam_error_structure:' in capsys.readouterr().err
