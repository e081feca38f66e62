#!/usr/bin/env python3
"""Benchmark of the gmapping port: cost per integrated scan, memory, map and pose accuracy.

Records two simulated runs with the Simulation class (pybullet, no ROS) along the
route of the slam rostest (out of the start room, across the corridor, into room
3, one turn on the spot), steering on the true pose like the rostest (the slip noise
corrupts the encoders only, so the path is the same in both runs), the odometry
integrated from the encoders at 1 kHz (progetto_esame.control.odometry), the laser at 40 Hz:

* ``clean``: no wheel slip, no laser noise;
* ``noisy``: the slam rostest's noise, wheel slip 0.02 white + 0.005 bias (seed 15: ~1 deg/m of
  heading drift, raw odometry ~0.55 m off at the end) and
  laser noise 0.01 m.

Then replays each run into GridSlamProcessor with config/gmapping.yaml's values for
30 and 80 particles, each replay in its own process (so its peak memory is its
own), and prints: integrated scans, CPU ms per integrated scan (mean, median, 90th
percentile, max, and the split match / integrate), the process's peak RSS above
its baseline with the data loaded, the tiles' memory, map precision / recall
against the true world (progetto_esame.evaluation.scoring) and the final and RMS position
error of the SLAM pose and of the raw odometry at the integrated scans.

Run from a sourced workspace: /usr/bin/python3 bench/bench_slam.py
(``--particles 30 80``, ``--cache DIR`` keeps the recordings for the next run).
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'src'))
from progetto_esame.common.world import load_world  # noqa: E402
from progetto_esame.evaluation.scoring import map_agreement, pose_error  # noqa: E402
from progetto_esame.slam import GMappingParams, GridSlamProcessor, LaserGeometry  # noqa: E402
from progetto_esame.slam.synthetic import RouteFollower  # noqa: E402

ROUTE = [(6.2, 3.5), (8.6, 4.6), (10.9, 5.3)]      # as test/rostest/test_slam.py
RHO, D, V, W_MAX = 0.033, 0.24, 0.2, 0.6
RUNS = {'clean': dict(wheel_slip_stddev=0.0, wheel_slip_bias_stddev=0.0, laser_noise_stddev=0.0),
        'noisy': dict(wheel_slip_stddev=0.02, wheel_slip_bias_stddev=0.005,
                      laser_noise_stddev=0.01)}
CONFIG = os.path.join(HERE, '..', 'config', 'gmapping.yaml')


def record(noise, seed=15, max_sim_time=200.0):
    """Drives the route in the simulator; returns stamps, scans, odometry and true poses."""
    from progetto_esame.control.odometry import DiffDriveOdometry
    from progetto_esame.sim.simulation import SimConfig, Simulation
    world = load_world()
    cfg = SimConfig(renderer='tiny', seed=seed, **noise)
    sim = Simulation(world, config=cfg)
    x0, y0, th0 = world.start
    odo = DiffDriveOdometry(RHO, D, x0, y0, th0)
    stamps, scans, odoms, truths = [], [], [], []
    route = RouteFollower(ROUTE, v=V, w_max=W_MAX, spin=2 * math.pi)
    t_ctrl, t_scan = 0.0, 0.0
    try:
        while sim.time < max_sim_time:
            sim.step()
            enc, _ = sim.wheel_states()
            odo.update(sim.time, enc[0], enc[1])
            if sim.time + 1e-9 >= t_scan:
                t_scan += 1.0 / 40
                stamps.append(sim.time)
                scans.append(sim.scan().astype(np.float32))
                odoms.append(odo.pose())
                truths.append(sim.true_pose()[0])
            if sim.time + 1e-9 < t_ctrl:
                continue
            t_ctrl += 0.05                                   # 20 Hz, as the rostest
            cmd = route.command(*sim.true_pose()[0])
            if cmd is None:
                break
            v, w = cmd
            sim.apply_wheel_speeds((v - w * D / 2) / RHO, (v + w * D / 2) / RHO)
        contacts = sim.contact_count
    finally:
        sim.close()
    return dict(stamps=np.array(stamps), scans=np.array(scans), odom=np.array(odoms),
                truth=np.array(truths), contacts=contacts,
                angle_min=cfg.laser_angle_min, angle_max=cfg.laser_angle_max,
                range_min=cfg.laser_range_min, range_max=cfg.laser_range_max)


def load_params(particles):
    """GMappingParams from config/gmapping.yaml, ``particles`` overridden."""
    with open(CONFIG) as f:
        data = yaml.safe_load(f)
    names = set(GMappingParams.names())
    kw = {k: v for k, v in data.items() if k in names}
    for k in ('maxUrange', 'maxRange', 'minimumScore', 'xmin', 'ymin', 'xmax', 'ymax'):
        if k in kw:
            kw[k] = float(kw[k])
    kw['particles'] = particles
    return GMappingParams(**kw).validate()


def _status_kb(field):
    """A memory field (kB) of /proc/self/status, e.g. VmRSS or VmHWM (the peak)."""
    with open('/proc/self/status') as f:
        for line in f:
            if line.startswith(field + ':'):
                return int(line.split()[1])
    return 0


def replay(path, particles, seed=1):
    """Runs the filter over a recording; returns the measurements as a dict."""
    rec = np.load(path)
    rec = {k: rec[k] for k in rec.files}
    try:                                   # reset the peak RSS to the current RSS
        with open('/proc/self/clear_refs', 'w') as f:
            f.write('5')
    except OSError:
        pass
    base_rss = _status_kb('VmRSS')
    slam = GridSlamProcessor(load_params(particles), seed=seed)
    n = rec['scans'].shape[1]
    angles = np.linspace(float(rec['angle_min']), float(rec['angle_max']), n)
    slam.configure_laser(LaserGeometry.from_pose(angles, 0.1, 0.0, 0.0),
                         float(rec['range_min']), float(rec['range_max']))
    cpu, match, integ, errs, odo_errs = [], [], [], [], []
    wall0 = time.perf_counter()
    for t, r, odom, truth in zip(rec['stamps'], rec['scans'], rec['odom'], rec['truth']):
        c0 = time.process_time()
        done = slam.process_scan(r.astype(float), odom, t)
        c1 = time.process_time()
        if done and slam.count > 1:
            cpu.append(c1 - c0)
            match.append(slam.timing['match'])
            integ.append(slam.timing['integrate'])
        if done:
            errs.append(pose_error(slam.best_pose(), truth)[0])
            odo_errs.append(pose_error(odom, truth)[0])
            last_truth = truth
    wall = time.perf_counter() - wall0
    m = slam.occupancy_grid()
    agree = map_agreement(m.data, m.resolution, m.origin, load_world(), rec['truth'][:, :2])
    final_pose = slam.best_pose()
    heading = pose_error(final_pose, last_truth)[1]
    cpu = np.array(cpu) * 1000
    return dict(particles=particles, integrated=slam.count, resamples=slam.resamples,
                ms_mean=float(cpu.mean()), ms_median=float(np.median(cpu)),
                ms_p90=float(np.percentile(cpu, 90)), ms_max=float(cpu.max()),
                ms_match=float(np.mean(match) * 1000), ms_integrate=float(np.mean(integ) * 1000),
                replay_wall_s=wall, sim_s=float(rec['stamps'][-1]),
                peak_rss_mb=(_status_kb('VmHWM') - base_rss) / 1024.0,
                tiles_mb=slam.grids.memory_bytes() / 1e6, tiles=slam.grids.tiles_in_use(),
                precision=agree.precision, recall=agree.recall,
                err_final=float(errs[-1]), err_rms=float(np.sqrt(np.mean(np.square(errs)))),
                err_max=float(np.max(errs)), heading_final_deg=math.degrees(float(heading)),
                odom_final=float(odo_errs[-1]),
                odom_rms=float(np.sqrt(np.mean(np.square(odo_errs)))))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--particles', type=int, nargs='+', default=[30, 80])
    ap.add_argument('--runs', nargs='+', default=list(RUNS), choices=list(RUNS))
    ap.add_argument('--cache', help='directory to keep the recordings in (reused when present)')
    ap.add_argument('--replay', help=argparse.SUPPRESS)    # internal: one replay, JSON out
    args = ap.parse_args()
    if args.replay:
        print(json.dumps(replay(args.replay, args.particles[0])))
        return 0
    tmp = None if args.cache else tempfile.TemporaryDirectory(prefix='bench_slam_')
    folder = args.cache or tmp.name
    os.makedirs(folder, exist_ok=True)
    rows = []
    for name in args.runs:
        path = os.path.join(folder, 'slam_run_%s.npz' % name)
        if not os.path.exists(path):
            t0 = time.perf_counter()
            rec = record(RUNS[name])
            np.savez_compressed(path, **rec)
            print('recorded %s run: %.1f s of sim time, %d scans, %d contacts, %.0f s wall'
                  % (name, rec['stamps'][-1], len(rec['stamps']), rec['contacts'],
                     time.perf_counter() - t0), flush=True)
        for n in args.particles:
            out = subprocess.run([sys.executable, os.path.abspath(__file__), '--replay', path,
                                  '--particles', str(n)], capture_output=True, text=True)
            if out.returncode != 0:
                print(out.stderr)
                return 1
            r = json.loads(out.stdout.strip().splitlines()[-1])
            r['run'] = name
            rows.append(r)
            print('.', end='', flush=True)
    print()
    print('load average during the run: %.1f %.1f %.1f (2 cores; CPU times are inflated '
          'when the machine is busy)' % os.getloadavg())
    head = ('run', 'N', 'scans', 'resampl', 'ms mean', 'median', 'p90', 'max', 'match', 'integr',
            'peak MB', 'tiles MB', 'prec', 'recall', 'err m', 'rms m', 'head deg',
            'odom err', 'odom rms')
    print(' '.join('%8s' % h for h in head))
    for r in rows:
        print(' '.join('%8s' % v for v in (
            r['run'], r['particles'], r['integrated'], r['resamples'], '%.1f' % r['ms_mean'],
            '%.1f' % r['ms_median'], '%.1f' % r['ms_p90'], '%.1f' % r['ms_max'],
            '%.1f' % r['ms_match'], '%.1f' % r['ms_integrate'], '%.0f' % r['peak_rss_mb'],
            '%.0f' % r['tiles_mb'], '%.3f' % r['precision'], '%.3f' % r['recall'],
            '%.3f' % r['err_final'], '%.3f' % r['err_rms'], '%.2f' % r['heading_final_deg'],
            '%.3f' % r['odom_final'], '%.3f' % r['odom_rms'])))
    print('ms: CPU time per integrated scan (360 beams); match / integr: its scan matching '
          'and map update parts; peak MB: peak RSS above the replay\'s baseline; err: SLAM '
          'position error at the end and RMS over the integrated scans; odom: raw odometry.')
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == '__main__':
    sys.exit(main())
