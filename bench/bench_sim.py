#!/usr/bin/env python3
"""Benchmark of the simulator: real-time factor and cost per sensor, printed as a table.

Part 1 runs the Simulation class alone (no ROS) on the report's world with the
report's sensor schedule: physics at 1 kHz, laser 40 Hz, camera 30 Hz, for each
renderer. Part 2 runs the sim_bridge node (roslaunch, real_time_factor 0 = as fast
as possible) and reads the sim-time progress from /clock, with and without a camera
subscriber, for the profiles. Run from a sourced workspace: /usr/bin/python3 bench/bench_sim.py
"""
import argparse
import math
import os
import signal
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'src'))
from progetto_esame.common.world import load_world  # noqa: E402
from progetto_esame.sim.simulation import SimConfig, Simulation  # noqa: E402


def library_run(renderer, sim_seconds, laser=True, camera_rate=0.0):
    """Steps the simulation like the bridge does; returns timings in seconds."""
    sim = Simulation(load_world(), config=SimConfig(renderer=renderer))
    try:
        sim.set_pose(5.5, 1.5, math.pi / 2)
        sim.apply_wheel_speeds(1.5, 2.0)        # drive a gentle arc in the start room
        t_phys = t_scan = t_cam = 0.0
        n_scan = n_cam = 0
        next_scan = next_cam = 0.0
        steps = int(round(sim_seconds / sim.cfg.dt))
        wall0 = time.perf_counter()
        for _ in range(steps):
            a = time.perf_counter()
            sim.step()
            t_phys += time.perf_counter() - a
            if laser and sim.time >= next_scan:
                next_scan += 1 / 40.0
                a = time.perf_counter()
                sim.scan()
                t_scan += time.perf_counter() - a
                n_scan += 1
            if camera_rate and sim.time >= next_cam:
                next_cam += 1 / camera_rate
                a = time.perf_counter()
                sim.camera_image()
                t_cam += time.perf_counter() - a
                n_cam += 1
        wall = time.perf_counter() - wall0
        return dict(renderer=sim.renderer_name, rtf=sim_seconds / wall,
                    step_us=1e6 * t_phys / steps,
                    scan_ms=1e3 * t_scan / max(n_scan, 1) if n_scan else float('nan'),
                    cam_ms=1e3 * t_cam / max(n_cam, 1) if n_cam else float('nan'))
    finally:
        sim.close()


def node_run(profile, subscribe_camera, wall_seconds):
    """Starts sim.launch as fast as possible; returns its real-time factor, read on /clock."""
    port = str(11600 + (os.getpid() % 300))
    env = dict(os.environ, ROS_MASTER_URI='http://localhost:' + port)
    core = subprocess.Popen(['roscore', '-p', port], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    launch = None
    try:
        time.sleep(3)
        launch = subprocess.Popen(['roslaunch', 'progetto_esame', 'sim.launch',
                                   'profile:=' + profile, 'real_time_factor:=0'], env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                  start_new_session=True)
        code = r'''
import rospy, time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
rospy.init_node('bench_probe')
clock = [0.0]
rospy.Subscriber('/clock', Clock, lambda m: clock.__setitem__(0, m.clock.to_sec()))
if %r:
    rospy.Subscriber('/my_robot/camera1/image_raw', Image, lambda m: None, queue_size=1,
                     buff_size=2**24)
while clock[0] <= 0: time.sleep(0.05)
time.sleep(2.0)
t0, w0 = clock[0], time.monotonic()
time.sleep(%f)
print(clock[0] - t0, time.monotonic() - w0)
''' % (subscribe_camera, wall_seconds)
        out = subprocess.run(['/usr/bin/python3', '-c', code], env=env, capture_output=True,
                             text=True, timeout=wall_seconds + 120).stdout.split()
        return float(out[0]) / float(out[1])
    finally:
        for p in (launch, core):
            if p is not None:
                os.killpg(p.pid, signal.SIGINT)
        for p in (launch, core):
            if p is not None:
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--sim-seconds', type=float, default=5.0)
    ap.add_argument('--node-seconds', type=float, default=15.0)
    ap.add_argument('--skip-node', action='store_true')
    a = ap.parse_args()

    print('## Simulation library, report world, %.0f s of sim time per row' % a.sim_seconds)
    print('| configuration | renderer | real-time factor | physics step (us) | scan (ms) '
          '| camera frame (ms) |')
    print('|---|---|---|---|---|---|')
    rows = [('physics only', 'tiny', False, 0.0), ('physics + laser 40 Hz', 'tiny', True, 0.0),
            ('+ camera 30 Hz 1280x720', 'egl', True, 30.0),
            ('+ camera 30 Hz 1280x720', 'tiny', True, 30.0),
            ('+ camera 2 Hz (profile fast)', 'egl', True, 2.0)]
    for label, renderer, laser, cam in rows:
        r = library_run(renderer, a.sim_seconds, laser, cam)
        print('| %s | %s | %.2f | %.0f | %.2f | %.1f |' % (
            label, r['renderer'], r['rtf'], r['step_us'], r['scan_ms'], r['cam_ms']), flush=True)

    if a.skip_node:
        return
    print()
    print('## sim_bridge node (ROS publishing included), real_time_factor 0, %.0f s wall per row'
          % a.node_seconds)
    print('| profile | camera subscribed | real-time factor |')
    print('|---|---|---|')
    for profile, cam in (('report', False), ('report', True), ('fast', True)):
        rtf = node_run(profile, cam, a.node_seconds)
        print('| %s | %s | %.2f |' % (profile, 'yes' if cam else 'no', rtf), flush=True)


if __name__ == '__main__':
    main()
