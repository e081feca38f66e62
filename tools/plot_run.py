#!/usr/bin/env python3
"""Renders the report's figures from a recorded run (a rosbag of the mission).

    plot_run.py RUN.bag OUTDIR [--world config/world.yaml] [--map maps/map.yaml]

Figures (PNG, matplotlib): trajectory with rooms and markers (true, odometry, SLAM),
planner force, odometry errors (x, y, norm, yaw), control tracking errors,
commanded linear/angular velocity, wheel commands, and the saved map beside the
true one. A table of the main figures is printed and written to OUTDIR/summary.md.
Record a run with ``roslaunch progetto_esame mission.launch record:=true``.
"""
import argparse
import os
import sys

import matplotlib
import numpy as np

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'src'))
from progetto_esame.common.geometry import yaw_from_quaternion  # noqa: E402
from progetto_esame.common.world import Box, load_world, rasterize  # noqa: E402


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def read_bag(path):
    """Pulls the series the figures need out of a bag into numpy arrays."""
    import rosbag
    s = {k: [] for k in ('gt', 'odom', 'force', 'err', 'cmd', 'wl', 'wr', 'map_odom',
                         'odom_tf', 'qr')}
    last_map = None
    with rosbag.Bag(path) as bag:
        for topic, m, t in bag.read_messages():
            if topic == '/my_robot/ground_truth':
                p = m.pose.pose
                s['gt'].append((m.header.stamp.to_sec(), p.position.x, p.position.y,
                                yaw_from_quaternion(p.orientation)))
            elif topic == '/my_robot/odom':
                s['odom'].append((m.header.stamp.to_sec(), m.position.x, m.position.y, m.yaw))
            elif topic == '/my_robot/cmd_planner':
                s['force'].append((t.to_sec(), m.acc_x, m.acc_y, m.theta_acc, m.stay_still))
            elif topic == '/control/tracking_error':
                s['err'].append((m.header.stamp.to_sec(), m.vector.x, m.vector.y, m.vector.z))
            elif topic == '/control/cmd_vel':
                s['cmd'].append((m.header.stamp.to_sec(), m.twist.linear.x, m.twist.angular.z))
            elif topic == '/my_robot/joint_left_controller/command':
                s['wl'].append((t.to_sec(), m.data))
            elif topic == '/my_robot/joint_right_controller/command':
                s['wr'].append((t.to_sec(), m.data))
            elif topic == '/opencv/qr_data':
                s['qr'].append((t.to_sec(), m.data))
            elif topic == '/map':
                last_map = m
            elif topic in ('/tf', '/tf_static'):
                for tr in m.transforms:
                    q, p = tr.transform.rotation, tr.transform.translation
                    row = (tr.header.stamp.to_sec(), p.x, p.y, yaw_from_quaternion(q))
                    if tr.header.frame_id == 'map' and tr.child_frame_id == 'odom':
                        s['map_odom'].append(row)
                    elif tr.header.frame_id == 'odom' and tr.child_frame_id == 'base_link':
                        s['odom_tf'].append(row)
    out = {k: (np.array(v, dtype=float) if k != 'qr' else v) for k, v in s.items()}
    out['map'] = last_map
    return out


def slam_poses(map_odom, odom_tf):
    """map -> base_link: each odom -> base_link composed with the latest map -> odom."""
    if len(map_odom) == 0 or len(odom_tf) == 0:
        return np.zeros((0, 4))
    idx = np.searchsorted(map_odom[:, 0], odom_tf[:, 0], side='right') - 1
    ok = idx >= 0
    mo, ob = map_odom[idx[ok]], odom_tf[ok]
    c, s = np.cos(mo[:, 3]), np.sin(mo[:, 3])
    x = mo[:, 1] + c * ob[:, 1] - s * ob[:, 2]
    y = mo[:, 2] + s * ob[:, 1] + c * ob[:, 2]
    return np.stack([ob[:, 0], x, y, _wrap(mo[:, 3] + ob[:, 3])], 1)


def interp_to(t, series):
    """Values of a (t, a, b, yaw) series at times ``t`` (yaw unwrapped first)."""
    out = [np.interp(t, series[:, 0], series[:, i]) for i in (1, 2)]
    out.append(_wrap(np.interp(t, series[:, 0], np.unwrap(series[:, 3]))))
    return np.stack(out, 1)


def draw_world(ax, world):
    for s in world.solids:
        if isinstance(s, Box):
            c = np.vstack([s.corners(), s.corners()[:1]])
            ax.fill(c[:, 0], c[:, 1], color='0.35' if s.kind == 'wall' else 'tan', lw=0)
        else:
            ax.add_patch(plt.Circle((s.cx, s.cy), s.radius, color='tan'))
    for r in world.rooms:
        ax.plot(*r.reference, 'k+', ms=8)
        ax.annotate(r.name, r.reference, textcoords='offset points', xytext=(4, 4), fontsize=8)
    for m in world.markers:
        ax.plot(m.x, m.y, 's', color='purple', ms=6)
        ax.annotate(m.id, (m.x, m.y), textcoords='offset points', xytext=(4, -10),
                    fontsize=8, color='purple')
    ax.set_aspect('equal')
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')


def figure(path, title, series, ylabel, limits=()):
    """One time plot: series is a list of (t, values, label)."""
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for t, v, label in series:
        ax.plot(t, v, lw=0.8, label=label)
    for lim in limits:
        ax.axhline(lim, color='r', ls='--', lw=0.7)
    ax.set_title(title)
    ax.set_xlabel('sim time (s)')
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    if len(series) > 1:
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('bag')
    ap.add_argument('outdir')
    ap.add_argument('--world', default=os.path.join(HERE, '..', 'config', 'world.yaml'))
    ap.add_argument('--map', default=None, help='a saved map .yaml to draw beside the truth')
    ap.add_argument('--v-max', type=float, default=0.066)
    ap.add_argument('--omega-max', type=float, default=0.275)
    a = ap.parse_args()
    os.makedirs(a.outdir, exist_ok=True)
    world = load_world(a.world)
    d = read_bag(a.bag)
    gt, odom = d['gt'], d['odom']
    if len(gt) == 0:
        sys.exit('%s has no /my_robot/ground_truth: was it recorded with record:=true?' % a.bag)
    slam = slam_poses(d['map_odom'], d['odom_tf'])
    rows = []

    fig, ax = plt.subplots(figsize=(8, 8))
    draw_world(ax, world)
    ax.plot(gt[:, 1], gt[:, 2], 'g-', lw=1.2, label='true')
    if len(odom):
        ax.plot(odom[:, 1], odom[:, 2], 'b--', lw=0.8, label='odometry')
    if len(slam):
        ax.plot(slam[:, 1], slam[:, 2], 'r:', lw=0.8, label='SLAM (map -> base_link)')
    for t, text in d['qr']:
        p = interp_to(np.array([t]), gt)[0]
        ax.plot(p[0], p[1], 'm*', ms=7)
    ax.legend(loc='lower right', fontsize=8)
    ax.set_title('Trajectory (%.0f s of sim time)' % (gt[-1, 0] - gt[0, 0]))
    fig.tight_layout()
    fig.savefig(os.path.join(a.outdir, 'trajectory.png'), dpi=110)
    plt.close(fig)

    f = d['force']
    if len(f):
        figure(os.path.join(a.outdir, 'planner_force.png'), "Planner's force",
               [(f[:, 0], f[:, 1], 'F_x'), (f[:, 0], f[:, 2], 'F_y'),
                (f[:, 0], np.hypot(f[:, 1], f[:, 2]), '|F|')], 'force (m/s^2)')
        rows.append(('planner force |F| max', '%.2f' % np.hypot(f[:, 1], f[:, 2]).max()))

    if len(odom):
        truth = interp_to(odom[:, 0], gt)
        ex, ey = odom[:, 1] - truth[:, 0], odom[:, 2] - truth[:, 1]
        eyaw = _wrap(odom[:, 3] - truth[:, 2])
        t = odom[:, 0]
        figure(os.path.join(a.outdir, 'odometry_error_xy.png'), 'Odometry error',
               [(t, ex, 'e_x'), (t, ey, 'e_y')], 'error (m)')
        figure(os.path.join(a.outdir, 'odometry_error_norm.png'), 'Odometry position error norm',
               [(t, np.hypot(ex, ey), '|e|')], 'error (m)')
        figure(os.path.join(a.outdir, 'odometry_error_yaw.png'), 'Odometry yaw error',
               [(t, np.degrees(eyaw), 'e_yaw')], 'error (deg)')
        rows += [('odometry position error max (m)', '%.4f' % np.hypot(ex, ey).max()),
                 ('odometry position error final (m)', '%.4f' % np.hypot(ex[-1], ey[-1])),
                 ('odometry yaw error max (deg)', '%.2f' % np.degrees(np.abs(eyaw)).max())]
    if len(slam):
        truth = interp_to(slam[:, 0], gt)
        es = np.hypot(slam[:, 1] - truth[:, 0], slam[:, 2] - truth[:, 1])
        figure(os.path.join(a.outdir, 'slam_error.png'), 'SLAM position error',
               [(slam[:, 0], es, '|e| SLAM')], 'error (m)')
        rows += [('SLAM position error max (m)', '%.4f' % es.max()),
                 ('SLAM position error final (m)', '%.4f' % es[-1])]

    e = d['err']
    if len(e):
        figure(os.path.join(a.outdir, 'control_error_xy.png'), "Control's tracking error",
               [(e[:, 0], e[:, 1], 'e1 (along)'), (e[:, 0], e[:, 2], 'e2 (across)')], 'error (m)')
        figure(os.path.join(a.outdir, 'control_error_yaw.png'), "Control's orientation error",
               [(e[:, 0], np.degrees(e[:, 3]), 'e3')], 'error (deg)')
        rows += [('tracking error |e1, e2| median (m)', '%.4f' % np.median(np.hypot(e[:, 1], e[:, 2]))),
                 ('tracking error e3 median (deg)', '%.2f' % np.degrees(np.median(np.abs(e[:, 3]))))]
    c = d['cmd']
    if len(c):
        figure(os.path.join(a.outdir, 'linear_velocity.png'), 'Linear velocity command',
               [(c[:, 0], c[:, 1], 'v')], 'v (m/s)', (a.v_max, -a.v_max))
        figure(os.path.join(a.outdir, 'angular_velocity.png'), 'Angular velocity command',
               [(c[:, 0], c[:, 2], 'omega')], 'omega (rad/s)', (a.omega_max, -a.omega_max))
        rows += [('|v| max (m/s)', '%.4f' % np.abs(c[:, 1]).max()),
                 ('|omega| max (rad/s)', '%.4f' % np.abs(c[:, 2]).max())]
    for key, name in (('wl', 'left'), ('wr', 'right')):
        w = d[key]
        if len(w):
            figure(os.path.join(a.outdir, 'wheel_command_%s.png' % name),
                   'Command to the %s joint' % name, [(w[:, 0], w[:, 1], name)], 'rad/s')

    map_yaml = a.map
    if map_yaml or d['map'] is not None:
        fig, axs = plt.subplots(1, 2, figsize=(12, 6))
        if map_yaml:
            from progetto_esame.common.map_io import load_map
            m = load_map(map_yaml)
            occ, res, origin = m.data.astype(np.int16), m.resolution, m.origin[:2]
        else:
            info = d['map'].info
            occ = np.array(d['map'].data, dtype=np.int16).reshape(info.height, info.width)
            res, origin = info.resolution, (info.origin.position.x, info.origin.position.y)
        h, w = occ.shape
        ext = [origin[0], origin[0] + w * res, origin[1], origin[1] + h * res]
        img = np.full(occ.shape, 0.8)
        img[(occ >= 0) & (occ < 20)] = 1.0
        img[occ >= 65] = 0.0
        axs[0].imshow(img, cmap='gray', origin='lower', extent=ext, vmin=0, vmax=1)
        axs[0].set_title('saved map' if map_yaml else 'last /map')
        truth = rasterize(world, res, origin, occ.shape, height=0.15)
        axs[1].imshow(np.where(truth, 0.0, 1.0), cmap='gray', origin='lower', extent=ext)
        axs[1].set_title('true occupancy (laser height)')
        for ax in axs:
            ax.set_xlabel('x (m)')
            ax.set_ylabel('y (m)')
        fig.tight_layout()
        fig.savefig(os.path.join(a.outdir, 'map_vs_truth.png'), dpi=110)
        plt.close(fig)

    rows.append(('markers decoded', ', '.join(sorted({t for _, t in d['qr']})) or 'none'))
    table = ['| figure | value |', '|---|---|'] + ['| %s | %s |' % r for r in rows]
    print('\n'.join(table))
    with open(os.path.join(a.outdir, 'summary.md'), 'w') as fh:
        fh.write('\n'.join(table) + '\n')


if __name__ == '__main__':
    main()
