#!/usr/bin/env python3
"""Benchmark of the odometry and the tracking control against the simulator's ground truth.

Runs the rostests control_straight (72 s straight along the corridor) and
control_figure8 (one 74 s figure-eight in the start room): simulator + odom +
control + the scripted planner, each saving what the nodes published. Prints a
table of max and RMS errors next to the report's bounds and the goal (half of
them), and writes plots like the report's figures 17-29 into bench/out/.

usage (from a sourced workspace, ~3.5 min):
    /usr/bin/python3 bench/bench_control.py [--rtf 1] [--only straight|figure8] [--reuse]
``--reuse`` only re-reads bench/out/*.npz (no simulation); ``--rtf 0`` runs the
simulator as fast as possible, to see what the nodes' latency costs.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, 'out')
SCENARIOS = ('straight', 'figure8')
MOTION = {'straight': 'straight', 'figure8': 'figure8'}
SETTLE = 2.0                      # s after the motion starts before the tracking error counts
REPORT = {'odom_pos': 8e-3, 'odom_yaw': 1.0, 'track_pos': 7e-3, 'track_yaw': 2.0}


def run_rostest(scenario, rtf):
    """Runs test/rostest/control_<scenario>.test, saving bench/out/<scenario>.npz."""
    os.makedirs(OUT, exist_ok=True)
    path = os.path.join(OUT, scenario + '.npz')
    if os.path.exists(path):
        os.remove(path)
    with tempfile.TemporaryDirectory(prefix='bench_control_') as tmp:
        t0 = time.monotonic()
        proc = subprocess.run(
            ['rostest', '--results-base-dir', tmp, 'progetto_esame', 'control_%s.test' % scenario,
             'save:=%s' % path, 'real_time_factor:=%s' % rtf],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        wall = time.monotonic() - t0
    ok = proc.returncode == 0 and 'RESULT: SUCCESS' in proc.stdout
    if not ok:
        failed = [ln.strip() for ln in proc.stdout.splitlines() if "[FAILURE]" in ln or "[ERROR]" in ln]
        print('bench_control: rostest %s failed: %s' % (scenario, failed or proc.stdout[-2000:]))
    if not os.path.exists(path):
        tail = '\n'.join(proc.stdout.splitlines()[-30:])
        sys.exit('bench_control: %s saved nothing; rostest said:\n%s' % (scenario, tail))
    return path, ok, wall


def load(path):
    d = np.load(path, allow_pickle=True)
    data = {k: d[k] for k in d.files}
    data['phases'] = [(str(k), float(a), float(b)) for k, a, b in data['phases']]
    return data


def window(a, t0, t1):
    return a[(a[:, 0] >= t0) & (a[:, 0] < t1)]


def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def world_tracking_error(d):
    """t, x_d - x, y_d - y, theta_d - theta in the world frame (reference vs odometry)."""
    od = {int(round(r[0] * 1e4)): r for r in d['odom']}
    rows = [(r[0], r[1] - od[k][1], r[2] - od[k][2], wrap(r[3] - od[k][3]))
            for r in d['des'] for k in [int(round(r[0] * 1e4))] if k in od]
    return np.array(rows).reshape(-1, 4)


def stats(d, scenario):
    """The numbers of the table for one run."""
    t0, t1 = next((a, b) for k, a, b in d['phases'] if k == MOTION[scenario])
    e = d['odom_vs_gt']
    pos, yaw = np.hypot(e[:, 1], e[:, 2]), np.degrees(np.abs(e[:, 3]))
    tr = window(d['err'], t0 + SETTLE, t1)
    tpos, tyaw = np.hypot(tr[:, 1], tr[:, 2]), np.degrees(np.abs(tr[:, 3]))
    true = window(d['des_vs_gt'], t0 + SETTLE, t1)
    gpos = np.hypot(true[:, 1], true[:, 2])
    gaps = np.diff(d['odom'][:, 0])
    rms = lambda a: float(np.sqrt(np.mean(np.square(a))))  # noqa: E731
    return {
        'odom_pos': (pos.max(), rms(pos)), 'odom_yaw': (yaw.max(), rms(yaw)),
        'track_pos': (tpos.max(), rms(tpos)), 'track_yaw': (tyaw.max(), rms(tyaw)),
        'true_pos': (gpos.max(), rms(gpos)),
        'wheel': max(np.abs(d['left'][:, 1]).max(), np.abs(d['right'][:, 1]).max()),
        'gaps': (int((gaps > 0.015).sum()), gaps.max() * 1e3),
        'duration': e[-1, 0] - e[0, 0], 'motion': t1 - t0,
    }


def print_table(results):
    def status(v, key):
        return 'ok' if v <= REPORT[key] / 2 else ('< report' if v <= REPORT[key] else 'OVER')
    print()
    print('%-9s %-32s %10s %10s %9s %9s  %s' % ('scenario', 'quantity', 'max', 'rms',
                                                'report', 'goal', 'vs goal'))
    print('-' * 98)
    for sc, (s, ok, wall) in results.items():
        rows = [('odometry position error (m)', 'odom_pos', '%.2e'),
                ('odometry yaw error (deg)', 'odom_yaw', '%.3f'),
                ('tracking position error (m)', 'track_pos', '%.2e'),
                ('tracking yaw error (deg)', 'track_yaw', '%.3f')]
        for label, key, f in rows:
            mx, rm = s[key]
            print('%-9s %-32s %10s %10s %9s %9s  %s' % (sc, label, f % mx, f % rm,
                                                        f % REPORT[key], f % (REPORT[key] / 2),
                                                        status(mx, key)))
        print('%-9s %-32s %10.2e %10.2e' % (sc, 'reference vs ground truth (m)', *s['true_pos']))
        print('%-9s %-32s %10.3f %10s %9s' % (sc, 'max wheel command (rad/s)', s['wheel'], '',
                                              '3.000'))
        print('%-9s %-32s %10d %10.1f   (count, max ms)' % (sc, 'odometry gaps > 15 ms',
                                                             *s['gaps']))
        print('%-9s %-32s %10.1f %10s   rostest %s%s' % (
            sc, 'motion / run (s of sim time)', s['motion'], '%.1f' % s['duration'],
            {True: 'passed', False: 'FAILED', None: 'not run'}[ok],
            '' if wall is None else ', %.0f s wall' % wall))
        print('-' * 98)


def plot(d, scenario):
    """PNGs like the report's figures 17-29 into bench/out/."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from progetto_esame.common.world import load_world
    from progetto_esame.control.tracking import ControlParams, max_wheel_speed
    p = ControlParams()
    files = []

    def save(fig, name):
        path = os.path.join(OUT, '%s_%s.png' % (scenario, name))
        fig.tight_layout()
        fig.savefig(path, dpi=90)
        plt.close(fig)
        files.append(path)

    # figure 17: trajectory (truth, odometry, reference) with the nearby solids
    fig, ax = plt.subplots(figsize=(7, 6))
    gt, od, des = d['gt'], d['odom'], d['des']
    for x1, y1, x2, y2 in load_world().segments(0.1):
        ax.plot([x1, x2], [y1, y2], 'k-', lw=1)
    ax.plot(gt[:, 1], gt[:, 2], 'g-', lw=2, label='ground truth')
    ax.plot(od[:, 1], od[:, 2], 'b--', lw=1, label='odometry')
    ax.plot(des[:, 1], des[:, 2], 'r:', lw=1, label='reference')
    pad = 0.6
    ax.set_xlim(gt[:, 1].min() - pad, gt[:, 1].max() + pad)
    ax.set_ylim(gt[:, 2].min() - pad, gt[:, 2].max() + pad)
    ax.set_aspect('equal')
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')
    ax.set_title('%s: trajectory (fig. 17)' % scenario)
    ax.legend()
    save(fig, 'fig17_trajectory')

    # figure 18: the planner's force
    pl = d['planner']
    fig, ax = plt.subplots(figsize=(8, 3))
    ax.plot(pl[:, 0], pl[:, 1], label='acc_x')
    ax.plot(pl[:, 0], pl[:, 2], label='acc_y')
    ax.plot(pl[:, 0], pl[:, 3], label='theta_acc')
    ax.set_xlabel('t (s)')
    ax.set_ylabel('m/s^2, rad/s^2')
    ax.set_title('%s: planner_msg (fig. 18)' % scenario)
    ax.legend()
    save(fig, 'fig18_planner_force')

    def stacked(panels, title, name):
        """One figure of panels sharing the time axis: (t, y, label, limit or None)."""
        fig, axs = plt.subplots(len(panels), 1, figsize=(8, 9), sharex=True)
        for a, (t, y, label, lim) in zip(axs, panels):
            a.plot(t, y, lw=0.8)
            if lim is not None:
                a.axhline(lim, color='r', ls='--', lw=0.8)
                a.axhline(-lim, color='r', ls='--', lw=0.8)
            a.set_ylabel(label)
            a.grid(True)
        axs[0].set_title('%s: %s' % (scenario, title))
        axs[-1].set_xlabel('t (s)')
        save(fig, name)

    e = d['odom_vs_gt']
    stacked([(e[:, 0], np.degrees(e[:, 3]), 'yaw error (deg)', None),
             (e[:, 0], np.hypot(e[:, 1], e[:, 2]), 'position error norm (m)', None),
             (e[:, 0], e[:, 1], 'error on x (m)', None),
             (e[:, 0], e[:, 2], 'error on y (m)', None)],
            'odometry - ground truth (figs. 19-22)', 'fig19-22_odometry_error')
    w = world_tracking_error(d)
    stacked([(w[:, 0], w[:, 1], 'x_d - x (m)', None), (w[:, 0], w[:, 2], 'y_d - y (m)', None),
             (w[:, 0], np.hypot(w[:, 1], w[:, 2]), 'norm (m)', None),
             (w[:, 0], np.degrees(w[:, 3]), 'theta_d - theta (deg)', None)],
            'control error, reference - odometry (figs. 23, 24, 26)', 'fig23-26_tracking_error')
    c, limit = d['cmd'], max_wheel_speed(p)
    stacked([(c[:, 0], c[:, 2], 'omega (rad/s)', p.omega_max),
             (c[:, 0], c[:, 1], 'v (m/s)', p.v_max),
             (d['left'][:, 0], d['left'][:, 1], 'left wheel (rad/s)', limit),
             (d['right'][:, 0], d['right'][:, 1], 'right wheel (rad/s)', limit)],
            'commands and their limits (figs. 25, 27-29)', 'fig25-29_commands')
    return files


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--rtf', default='1', help='real_time_factor of the simulator (default 1)')
    ap.add_argument('--only', choices=SCENARIOS)
    ap.add_argument('--reuse', action='store_true', help='re-read bench/out/*.npz, no runs')
    args = ap.parse_args()
    results, plots = {}, []
    for sc in ([args.only] if args.only else SCENARIOS):
        if args.reuse:
            path, ok, wall = os.path.join(OUT, sc + '.npz'), None, None
            if not os.path.exists(path):
                sys.exit('bench_control: no %s; run without --reuse first' % path)
        else:
            print('bench_control: running %s (real_time_factor %s) ...' % (sc, args.rtf), flush=True)
            path, ok, wall = run_rostest(sc, args.rtf)
        d = load(path)
        results[sc] = (stats(d, sc), ok, wall)
        plots += plot(d, sc)
    print_table(results)
    print('plots:', *plots, sep='\n  ')
    if any(ok is False for _, ok, _ in results.values()):
        sys.exit(1)


if __name__ == '__main__':
    main()
