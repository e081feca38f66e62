#!/usr/bin/env python3
"""The mission on the test worlds (test/worlds/*.yaml) x seeds: a table of how it went.

Default: the kinematic robot of test/unit/planner_sim.py (a unicycle with the control
node's limits, exact laser ray casts, a map built only from what the laser saw at the
true pose, markers seen by a camera model within 2.5 m): fast, and the same planner
code as the node. Columns: found (the wanted marker) / home (back within 0.5 m) /
contacts (steps closer than the robot radius to a solid) / sim time / the map's
precision and recall (evaluation.scoring.map_agreement) / replans and escapes / the
issue's time target (path length at 0.06 m/s + 60 s per room) x 1.5.

    bench/bench_worlds.py [--worlds doorway_080,u_trap] [--seeds 3] [--t-max 1800]

CPU time per run is printed too (resource.getrusage).

``--real``: the real mission instead (``roslaunch progetto_esame mission.launch
world:=W seed:=S``, the fast profile, lockstep; with ``--missions`` the planner is
given test/worlds/missions/W.yaml instead of the world file), one at a
time on its own master (port ``--port``, default 11414). A recorder child (this script
with ``--record``) keeps /my_robot/ground_truth, /my_robot/collisions and
/planner/result; the table's columns come from them, the saved map (scored against
the true world over the walls in view of the true path) and the planner's log lines
(replans, escapes). cpu_s there is the CPU of the whole launch (its children's
rusage). Source scripts/env.sh first.
"""
import argparse
import glob
import json
import math
import os
import re
import resource
import signal
import subprocess
import sys
import time

import numpy as np
import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, '..', 'src'))
sys.path.insert(0, os.path.join(HERE, '..', 'test', 'unit'))
from planner_sim import KinematicRobot, run_mission  # noqa: E402

from progetto_esame.common.world import load_world  # noqa: E402
from progetto_esame.evaluation.scoring import map_agreement  # noqa: E402
from progetto_esame.planning.mission import Mission, MissionParams  # noqa: E402

WORLDS = os.path.join(HERE, '..', 'test', 'worlds')
CONFIG = os.path.join(HERE, '..', 'config')
#: ``--worlds default``: the report's building, its mission from config/mission.yaml
DEFAULT_WORLD = os.path.join(CONFIG, 'world.yaml')


def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def run(path, seed, t_max, figure=None):
    """One mission on the world file ``path``; a dict of the table's columns. With
    ``figure`` (a .png path) the final map, the first global path planned on a map from
    the start, and the robot's path are drawn."""
    world = load_world(path)
    rooms, wanted = world_mission(path)
    m = Mission(world, MissionParams(rooms=list(rooms), wanted_marker=wanted),
                rng=np.random.default_rng(seed))
    c0 = cpu()
    robot = KinematicRobot(world, world.start, noise=0.01, seed=seed)
    paths = []

    def keep_path(rb, mission):
        if not paths and rb.t > 1.0 and mission.nav.path is not None:
            paths.append(np.array(mission.nav.path))
    robot, raymap = run_mission(world, m, t_max=t_max, robot=robot, on_step=keep_path)
    if figure:
        draw(figure, world, raymap, paths[0] if paths else None, np.array(robot.path))
    r = m.result()
    path_xy = np.array(robot.path)[:, :2]
    length = float(np.hypot(*np.diff(path_xy, axis=0).T).sum())
    agree = map_agreement(raymap.data(), raymap.resolution, raymap.origin[:2], world, path_xy)
    home = math.hypot(robot.pose[0] - world.start[0], robot.pose[1] - world.start[1]) < 0.5
    exists = any(mk.id == wanted for mk in world.markers)
    return {
        'world': world.name, 'seed': seed, 'found': r['found'], 'exists': exists,
        'home': bool(r['home_reached'] and home), 'contacts': robot.contacts,
        'min_clear': robot.min_clearance, 'sim_time': robot.t, 'finished': m.finished,
        'precision': agree.precision, 'recall': agree.recall,
        'replans': sum('replan' in e for e in m.events),
        'escapes': sum('escape' in e and 'random goal' in e for e in m.events),
        'target': 1.5 * (length / 0.06 + 60.0 * len(rooms)), 'cpu': cpu() - c0,
        'events': m.events}


MISSIONS = os.path.join(WORLDS, 'missions')


def world_mission(path):
    """(rooms in order, wanted marker) of a world file's ``mission`` section."""
    world = load_world(path)
    with open(path) as f:
        spec = yaml.safe_load(f).get('mission')
    if spec is None:                         # the default world: config/mission.yaml's
        with open(os.path.join(CONFIG, 'mission.yaml')) as f:
            spec = yaml.safe_load(f)
    return list(spec.get('rooms') or [r.name for r in world.rooms]), spec.get('wanted_marker', 'id1')


def children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def record(out, wall_timeout):
    """The recorder child of ``--real``: ground truth, contacts and the result until the
    result comes (or ``wall_timeout`` s), written to ``out`` as JSON."""
    import rosgraph
    import rospy
    from nav_msgs.msg import Odometry
    from std_msgs.msg import String, UInt32
    t0 = time.monotonic()
    while not rosgraph.is_master_online() and time.monotonic() - t0 < 120.0:
        time.sleep(0.2)                      # the launch starts its own master
    # anonymous: registering while the master comes up once shut a run's recorder down
    # ("new node registered with same name") and ended the default world's run at 107 s
    rospy.init_node('bench_worlds_recorder', anonymous=True, disable_signals=True)
    box = {'path': [], 'contacts': None, 'result': None, 't_last': 0.0}

    def on_gt(m):
        p = m.pose.pose.position
        box['path'].append((p.x, p.y))
        box['t_last'] = m.header.stamp.to_sec()

    def on_contacts(m):
        box['contacts'] = int(m.data)

    def on_result(m):
        box['result'] = json.loads(m.data)

    rospy.Subscriber('/my_robot/ground_truth', Odometry, on_gt, queue_size=1000)
    rospy.Subscriber('/my_robot/collisions', UInt32, on_contacts)
    rospy.Subscriber('/planner/result', String, on_result)
    t0 = time.monotonic()
    while box['result'] is None and time.monotonic() - t0 < wall_timeout \
            and not rospy.is_shutdown():
        time.sleep(0.5)                      # polling for the result (a bench, not a node)
    if box['result'] is not None:           # the final contact count, latched
        t1 = time.monotonic()
        while box['contacts'] is None and time.monotonic() - t1 < 5.0:
            time.sleep(0.1)
    with open(out, 'w') as f:
        json.dump(box, f)


def run_real(path, seed, wall_timeout, port, logdir, missions=False):
    """One real mission (module doc); a dict of the table's columns."""
    from progetto_esame.common.map_io import load_map
    from progetto_esame.evaluation.scoring import truth_grid
    world = load_world(path)
    name = os.path.splitext(os.path.basename(path))[0]
    rooms, wanted = world_mission(path)
    tag = '%s_s%d' % (name, seed)
    folder = os.path.join(logdir, tag)
    os.makedirs(folder, exist_ok=True)
    env = dict(os.environ, ROS_MASTER_URI='http://localhost:%d' % port)
    args = ['roslaunch', '-p', str(port), 'progetto_esame', 'mission.launch',
            'world:=' + os.path.abspath(path), 'seed:=%d' % seed, 'map_folder:=' + folder]
    mission_file = (os.path.join(CONFIG, 'mission_report.yaml') if path == DEFAULT_WORLD
                    else os.path.join(MISSIONS, name + '.yaml'))
    if missions and os.path.exists(mission_file):
        args.append('mission:=' + os.path.abspath(mission_file))
    else:
        args += ['rooms:=[%s]' % ', '.join(rooms), 'wanted_marker:=' + wanted]
    log = open(os.path.join(folder, 'launch.log'), 'w')
    c0 = children_cpu()
    t0 = time.monotonic()
    launch = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=env,
                              start_new_session=True)
    out = os.path.join(folder, 'record.json')
    rec = subprocess.Popen([sys.executable, os.path.abspath(__file__), '--record', out,
                            '--wall-timeout', str(wall_timeout)], env=env,
                           stdout=open(os.path.join(folder, 'record.log'), 'w'),
                           stderr=subprocess.STDOUT)
    rec.wait()
    try:
        launch.wait(timeout=60.0)
    except subprocess.TimeoutExpired:
        os.killpg(launch.pid, signal.SIGINT)
        try:
            launch.wait(timeout=30.0)
        except subprocess.TimeoutExpired:
            os.killpg(launch.pid, signal.SIGKILL)
            launch.wait()
    log.close()
    wall = time.monotonic() - t0
    with open(out) as f:
        box = json.load(f)
    with open(os.path.join(folder, 'launch.log')) as f:
        lines = [ln for ln in f if 'planner: ' in ln]
    res = box['result'] or {}
    path_xy = np.array(box['path'] or [world.start[:2]], float)
    length = float(np.hypot(*np.diff(path_xy, axis=0).T).sum()) if len(path_xy) > 1 else 0.0
    prec = rec_ = float('nan')
    if res.get('map_path'):
        m = load_map(res['map_path'])
        truth = truth_grid(world, m.resolution, m.origin[:2], m.data.shape)
        ag = map_agreement(m.data, m.resolution, m.origin[:2], world, path_xy, truth=truth)
        prec, rec_ = ag.precision, ag.recall
    home = (bool(res.get('home_reached')) and
            math.hypot(path_xy[-1, 0] - world.start[0], path_xy[-1, 1] - world.start[1]) < 0.5)
    return {
        'world': world.name, 'seed': seed, 'found': bool(res.get('found')),
        'exists': any(mk.id == wanted for mk in world.markers), 'home': home,
        'contacts': box['contacts'] if box['contacts'] is not None else -1,
        'min_clear': float('nan'),
        'sim_time': float(res.get('sim_time') or box['t_last']), 'finished': bool(res),
        'precision': prec, 'recall': rec_,
        'replans': sum(bool(re.search(r'replan \d', ln)) for ln in lines),
        'escapes': sum('escape' in ln and 'random goal' in ln for ln in lines),
        'target': 1.5 * (length / 0.06 + 60.0 * len(rooms)), 'cpu': children_cpu() - c0,
        'wall': wall, 'outcome': res.get('outcome', 'no result'),
        'events': [ln.rstrip() for ln in lines if 'mission result' not in ln][-40:]}


def draw(png, world, raymap, plan, robot_path):
    """The map (grey: unknown, black: occupied), a global path (blue), the robot's path (red)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    d = raymap.data().astype(float)
    img = np.where(d < 0, 0.75, np.where(d >= 65, 0.0, 1.0))
    h, w = d.shape
    ox, oy, _ = raymap.origin
    fig, ax = plt.subplots(figsize=(7, 7 * h / w + 0.6))
    ax.imshow(img, cmap='gray', vmin=0, vmax=1, origin='lower',
              extent=(ox, ox + w * raymap.resolution, oy, oy + h * raymap.resolution))
    if plan is not None:
        ax.plot(plan[:, 0], plan[:, 1], '-', color='tab:blue', lw=2, label='first global path')
    ax.plot(robot_path[:, 0], robot_path[:, 1], '-', color='tab:red', lw=1, label='robot')
    for r in world.rooms:
        ax.plot(*r.reference, 'x', color='tab:green')
    for mk in world.markers:
        ax.plot(mk.x, mk.y, 's', color='tab:orange', ms=5)
    ax.set_title('%s: map of what the laser saw, global path, robot path' % world.name)
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')
    ax.legend(loc='upper left', fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--worlds', default='', help='comma-separated names (default: all of '
                    'test/worlds; "default": config/world.yaml with config/mission.yaml)')
    ap.add_argument('--seeds', type=int, default=3)
    ap.add_argument('--t-max', type=float, default=1800.0, help='s of sim time per run')
    ap.add_argument('--events', action='store_true', help='print each run\'s mission log')
    ap.add_argument('--figure', default='', help='draw the first run into this .png')
    ap.add_argument('--real', action='store_true', help='the real mission (roslaunch), module doc')
    ap.add_argument('--port', type=int, default=11414, help='--real: the ROS master port')
    ap.add_argument('--wall-timeout', type=float, default=1500.0,
                    help='--real: wall s a run may take')
    ap.add_argument('--seed0', type=int, default=0, help='first seed')
    ap.add_argument('--logdir', default='/tmp/bench_worlds_real', help='--real: logs and maps')
    ap.add_argument('--missions', action='store_true',
                    help='--real: give the planner test/worlds/missions/W.yaml (no world file)')
    ap.add_argument('--record', default='', help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.record:
        record(a.record, a.wall_timeout)
        return
    paths = sorted(glob.glob(os.path.join(WORLDS, '*.yaml')))
    if a.worlds:
        want = set(a.worlds.split(','))
        paths = ([DEFAULT_WORLD] if 'default' in want else []) + [
            p for p in paths if os.path.splitext(os.path.basename(p))[0] in want]
    print('%-24s %4s %5s %4s %8s %9s %8s %8s %9s %7s %7s %9s %7s' % (
        'world', 'seed', 'found', 'home', 'contacts', 'min_clr_m', 'sim_s', 'target_s',
        'precision', 'recall', 'replans', 'escapes', 'cpu_s'))
    ok = 0
    rows = []
    for p in paths:
        for seed in range(a.seed0, a.seed0 + a.seeds):
            if a.real:
                r = run_real(p, seed, a.wall_timeout, a.port, a.logdir, a.missions)
            else:
                r = run(p, seed, a.t_max, a.figure if not rows else None)
            rows.append(r)
            good = (r['found'] or not r['exists']) and r['home'] and r['contacts'] == 0
            ok += good
            print('%-24s %4d %5s %4s %8d %9.3f %8.1f %8.1f %9.3f %7.3f %7d %9d %7.1f' % (
                r['world'], seed, 'yes' if r['found'] else 'no', 'yes' if r['home'] else 'no',
                r['contacts'], r['min_clear'], r['sim_time'], r['target'], r['precision'],
                r['recall'], r['replans'], r['escapes'], r['cpu']), flush=True)
            if a.real:
                print('    outcome %s, wall %.0f s' % (r['outcome'], r['wall']), flush=True)
            if a.events or not good:
                for e in r['events']:
                    print('    ' + e)
    print('success (found or absent, home, 0 contacts): %d / %d' % (ok, len(rows)))
    print('within the time target: %d / %d' % (sum(r['sim_time'] <= r['target'] for r in rows),
                                               len(rows)))


if __name__ == '__main__':
    main()
