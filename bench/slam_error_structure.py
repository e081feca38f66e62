#!/usr/bin/env python3
"""Relative pose error of SLAM trajectories and of the bag's odometry, by lag.

    slam_error_structure.py --poses POSES.csv LABEL=TRAJECTORY.csv [LABEL=...] [--lags 1 4 16]

``POSES.csv`` is what ../shared/tools/carmen_to_bag.py writes beside a bag (stamp,
ref_x, ref_y, ref_theta, odom_x, odom_y, odom_theta); each trajectory is
slam_gmapping_replay's ``stamp,x,y,theta`` CSV. For each trajectory and for the
odometry at the same stamps, prints the RMS of the relative pose error
(``evaluation.scoring.relative_pose_error``) over pairs of poses ``lag`` updates
apart: a trajectory whose error grows with the lag is wrong a little at every step
(a drift), one whose error does not is jittering about a consistent map. docs/slam.md
(session 11) reads the filter's and the odometry's from it.
"""
import argparse
import csv
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'src'))
from progetto_esame.evaluation.scoring import relative_pose_error  # noqa: E402


def read_poses(path: str):
    """(stamps (N,), reference poses (N, 3), odometry poses (N, 3)) of a poses CSV."""
    with open(path) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError('%s: no rows' % path)
    t = np.array([float(r['stamp']) for r in rows])
    ref = np.array([[float(r[k]) for k in ('ref_x', 'ref_y', 'ref_theta')] for r in rows])
    odo = np.array([[float(r[k]) for k in ('odom_x', 'odom_y', 'odom_theta')] for r in rows])
    return t, ref, odo


def matched(t_ref, traj, tol: float = 0.05):
    """(rows of ``traj`` (stamp, x, y, theta) that have a reference stamp within
    ``tol`` s, the index of that reference row for each)."""
    j = np.clip(np.searchsorted(t_ref, traj[:, 0]), 1, len(t_ref) - 1)
    j = np.where(np.abs(t_ref[j - 1] - traj[:, 0]) < np.abs(t_ref[j] - traj[:, 0]), j - 1, j)
    ok = np.abs(t_ref[j] - traj[:, 0]) <= tol
    return traj[ok], j[ok]


def rpe_row(est, ref, lags):
    """RMS translation (m) and heading (deg) error per lag."""
    out = []
    for k in lags:
        d, th = relative_pose_error(est, ref, k)
        out.append((math.sqrt(float(np.mean(d ** 2))) if len(d) else math.nan,
                    math.degrees(math.sqrt(float(np.mean(th ** 2)))) if len(th) else math.nan))
    return out


def main(argv=None) -> int:
    """Command line entry point (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--poses', required=True)
    ap.add_argument('--lags', type=int, nargs='+', default=[1, 4, 16])
    ap.add_argument('trajectories', nargs='+', metavar='LABEL=CSV')
    a = ap.parse_args(argv)
    try:
        t_ref, ref, odo = read_poses(a.poses)
        head = ' | '.join('lag %d: m, deg' % k for k in a.lags)
        print('| trajectory | poses | %s |' % head)
        print('|---|---|%s|' % '---|' * len(a.lags))
        for spec in a.trajectories:
            label, _, path = spec.rpartition('=')
            traj = np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)
            rows, j = matched(t_ref, traj)
            for name, est in ((label or path, rows[:, 1:4]), ('odometry at its stamps', odo[j])):
                cells = ' | '.join('%.3f, %.2f' % v for v in rpe_row(est, ref[j], a.lags))
                print('| %s | %d | %s |' % (name, len(rows), cells))
    except (OSError, ValueError, KeyError) as e:
        print('slam_error_structure: %s' % e, file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
