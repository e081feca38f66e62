#!/usr/bin/env python3
"""The mission-replay experiment: one recorded mission replayed offline through the SLAM
with several filter seeds, every map scored against the true world.

It is the experiment behind the SLAM's tuning notes (the odometry prior's width, the
free-cell test): with no loop closure, a mission's map keeps every cell-scale wander of
the matcher, and the spread over filter seeds on one recording shows how much of a
mission map's quality is luck. It writes one results file, ``docs/replay_mission.md``
(the code's comments point there instead of restating its numbers).

    /usr/bin/python3 bench/replay_mission.py --seeds 8                 # records a mission first
    /usr/bin/python3 bench/replay_mission.py --bag run.bag --seeds 8   # a bag of `make run ARGS=record:=true`

The bag needs /my_robot/laser/scan, /my_robot/odom and /my_robot/ground_truth (mission.launch's
``record:=true`` keeps them). The filter gets config/gmapping.yaml (or ``--params``); the
laser's mount comes from the URDF. Each map is scored by progetto_esame.evaluation.scoring:
precision, recall over the true wall surface in view of the true path, and the share of
each room's free cells mapped; the pose error is the best particle's against the truth at
the integrated scans. Run from a sourced workspace (scripts/env.sh).
"""
import argparse
import datetime
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, '..'))
sys.path.insert(0, os.path.join(ROOT, 'src'))
from progetto_esame.common.params import MISSING, fill_params  # noqa: E402
from progetto_esame.common.robot_model import load_robot_model  # noqa: E402
from progetto_esame.common.world import default_world_path, load_world  # noqa: E402
from progetto_esame.evaluation.scoring import (  # noqa: E402
    interpolate_poses,
    map_agreement,
    pose_error,
    room_coverage,
    truth_grid,
    visible_surface,
)
from progetto_esame.slam import GMappingParams, GridSlamProcessor, LaserGeometry  # noqa: E402

SCAN, ODOM, TRUTH = '/my_robot/laser/scan', '/my_robot/odom', '/my_robot/ground_truth'


def record_mission(bag: str, port: int = 11499) -> None:
    """Runs the default mission (scripts/run_mission.sh) and records ``bag``."""
    env = dict(os.environ, ROS_PORT=str(port))
    subprocess.run([os.path.join(ROOT, 'scripts', 'run_mission.sh'), 'record:=true',
                    'bag:=' + bag], check=True, env=env)


def read_bag(path: str) -> dict:
    """Scans, the odometry pose and the true pose at each scan's stamp, from a mission bag."""
    import rosbag

    from progetto_esame.common.geometry import yaw_from_quaternion
    scans, t_scan, odo, t_odo, gt, t_gt = [], [], [], [], [], []
    meta = None
    with rosbag.Bag(path) as b:
        for topic, m, _ in b.read_messages(topics=[SCAN, ODOM, TRUTH]):
            t = m.header.stamp.to_sec()
            if topic == SCAN:
                scans.append(np.asarray(m.ranges, dtype=np.float32))
                t_scan.append(t)
                meta = meta or (m.angle_min, m.angle_increment, m.range_min, m.range_max)
            elif topic == ODOM:
                odo.append((m.position.x, m.position.y, m.yaw))
                t_odo.append(t)
            else:
                p = m.pose.pose
                gt.append((p.position.x, p.position.y, yaw_from_quaternion(p.orientation)))
                t_gt.append(t)
    if not scans or not odo or not gt:
        raise SystemExit('%s: needs %s, %s and %s (record:=true keeps them)'
                         % (path, SCAN, ODOM, TRUTH))
    t_scan = np.array(t_scan)
    return dict(stamps=t_scan, scans=np.array(scans),
                odom=interpolate_poses(t_scan, np.array(t_odo), np.array(odo)),
                truth=interpolate_poses(t_scan, np.array(t_gt), np.array(gt)),
                path=np.array(gt)[:, :2], angle_min=meta[0], angle_increment=meta[1],
                range_min=meta[2], range_max=meta[3])


def load_params(path: str) -> GMappingParams:
    """GMappingParams from a slam_gmapping yaml (keys it does not know are ignored)."""
    with open(path) as f:
        data = yaml.safe_load(f) or {}
    return fill_params(GMappingParams, lambda name: data.get(name, MISSING))


def replay(rec: dict, params: GMappingParams, seed: int, world, scoring: dict) -> dict:
    """One filter run over the recording; its map and pose errors."""
    slam = GridSlamProcessor(params, seed=seed)
    n = rec['scans'].shape[1]
    angles = rec['angle_min'] + rec['angle_increment'] * np.arange(n)
    mount = load_robot_model().mount('laser')
    slam.configure_laser(LaserGeometry.from_pose(angles, mount[0], mount[1], 0.0),
                         rec['range_min'], rec['range_max'])
    errs = []
    c0 = time.process_time()
    for t, r, odom, truth in zip(rec['stamps'], rec['scans'], rec['odom'], rec['truth']):
        if slam.process_scan(r.astype(float), odom, t):
            errs.append(float(pose_error(slam.best_pose(), truth)[0]))
    cpu = time.process_time() - c0
    m = slam.occupancy_grid()
    key = (m.data.shape, tuple(m.origin))
    if key not in scoring:
        truth_cells = truth_grid(world, m.resolution, m.origin, m.data.shape)
        scoring[key] = (truth_cells, visible_surface(world, m.resolution, m.origin,
                                                     m.data.shape, rec['path']))
    truth_cells, visible = scoring[key]
    ag = map_agreement(m.data, m.resolution, m.origin, world, truth=truth_cells, visible=visible)
    cov = [room_coverage(m.data, m.resolution, m.origin, world, room, truth=truth_cells)
           for room in world.rooms]
    return dict(seed=seed, updates=slam.count, resamples=slam.resamples,
                precision=ag.precision, recall=ag.recall, min_room_coverage=min(cov),
                err_final=errs[-1], err_max=max(errs), cpu_ms=1000.0 * cpu / max(slam.count, 1))


def write_results(path: str, bag: str, rec: dict, params_path: str, rows: list) -> None:
    """The results file: what was run and one row per seed, then the spread."""
    def spread(key, fmt):
        v = np.array([r[key] for r in rows])
        return (fmt + ' - ' + fmt + ' (mean ' + fmt + ')') % (v.min(), v.max(), v.mean())
    lines = [
        '# Mission replay: one recorded mission, the SLAM replayed with several seeds',
        '',
        'Written by `bench/replay_mission.py` on %s; do not edit by hand.' %
        datetime.date.today().isoformat(),
        '',
        '- recording: `%s`, %d scans over %.0f s of sim time' %
        (os.path.basename(bag), len(rec['stamps']), rec['stamps'][-1] - rec['stamps'][0]),
        '- parameters: `%s`' % os.path.relpath(params_path, ROOT),
        '- scoring: precision of the occupied cells (1-cell tolerance), recall over the true '
        'wall surface in view of the true path (4 m), the lowest share of a room\'s free '
        'cells mapped, the best particle\'s position error at the integrated scans',
        '',
        '| seed | updates | resamples | precision | recall | min room coverage | '
        'final error (m) | max error (m) | CPU ms / update |',
        '|---|---|---|---|---|---|---|---|---|',
    ]
    for r in rows:
        lines.append('| %d | %d | %d | %.3f | %.3f | %.3f | %.3f | %.3f | %.0f |' % (
            r['seed'], r['updates'], r['resamples'], r['precision'], r['recall'],
            r['min_room_coverage'], r['err_final'], r['err_max'], r['cpu_ms']))
    lines += ['', 'Over %d seeds: precision %s, recall %s, min room coverage %s, max error %s m.'
              % (len(rows), spread('precision', '%.3f'), spread('recall', '%.3f'),
                 spread('min_room_coverage', '%.3f'), spread('err_max', '%.3f')), '']
    with open(path, 'w') as f:
        f.write('\n'.join(lines))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--bag', help='a recorded mission (default: record one now)')
    ap.add_argument('--seeds', type=int, default=8, help='filter seeds 0..N-1')
    ap.add_argument('--params', default=os.path.join(ROOT, 'config', 'gmapping.yaml'))
    ap.add_argument('--world', default=default_world_path())
    ap.add_argument('--out', default=os.path.join(ROOT, 'docs', 'replay_mission.md'))
    a = ap.parse_args()
    bag = a.bag
    if bag is None:
        bag = os.path.join(tempfile.mkdtemp(prefix='replay_mission_'), 'mission.bag')
        print('recording the default mission into %s (a few minutes)' % bag, flush=True)
        record_mission(bag)
    rec = read_bag(bag)
    world, params = load_world(a.world), load_params(a.params)
    print('| seed | updates | resamples | precision | recall | min room cov | final err m | '
          'max err m | CPU ms/update |', flush=True)
    rows, scoring = [], {}
    for seed in range(a.seeds):
        r = replay(rec, params, seed, world, scoring)
        rows.append(r)
        print('| %d | %d | %d | %.3f | %.3f | %.3f | %.3f | %.3f | %.0f |' % (
            seed, r['updates'], r['resamples'], r['precision'], r['recall'],
            r['min_room_coverage'], r['err_final'], r['err_max'], r['cpu_ms']), flush=True)
    write_results(a.out, bag, rec, a.params, rows)
    print('written: %s' % a.out)


if __name__ == '__main__':
    main()
